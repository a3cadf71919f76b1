"""Explicit-SIMD building blocks of the aero lookup, callable from ``numba.njit`` code.

``weighted_rows8(data, nodes, w, col, acc, dst)`` does, for the 16 corners of an
interpolation cell::

    acc[dst : dst + 8] = sum_{k = 0..15} w[k] * data[nodes[k], col : col + 8]

as one 8-wide vector of float64 (AVX-512: one register; AVX2/SSE: LLVM splits it);
``weighted_rows16`` does the same for 16 adjacent channels, two 8-wide sums advanced together
corner by corner, and ``weighted_rows12`` for 12 (an 8-wide and a 4-wide sum: a control's two
deflections, 6 channels each, without the 4 channels after them: a lookup in cache 0.92x the
time with a 16-channel read). The sum of each channel
runs over k in order, a multiply then an add each (no fused multiply-add), so every result is
bit for bit the plain scalar loop ``s = 0; for k: s = s + w[k] * row_k[c]``: vectorising
changes the speed, not the numbers. The wider form is faster for the same result: each
8-channel sum is a chain of 16 dependent adds (about 4 cycles each), and two chains advanced
side by side keep the adders busy where one chain waits on itself (a cell's sums 0.86x the
time in cache; three chains side by side were no faster).

Why hand-written: LLVM does not vectorise the scalar form by itself. Eight accumulators over
eight adjacent channels of each corner's row stay scalar (it cannot prove that the
accumulator array and the table do not overlap, and with reassociation allowed it vectorises
across the 16 corners instead, with slow gathers). Building the vector in the IR needs no
such proof. Bounds are not checked: ``data`` must be C-contiguous 2-D float64 with ``col + n
<= data.shape[1]`` (n = 8, 12 or 16 channels; the lookup pads its rows for that), ``nodes`` 16
valid row indices, ``w`` 16 weights, ``acc`` 1-D float64 with ``dst + n <= acc.shape[0]``.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["CORNERS", "WIDTH", "weighted_rows8", "weighted_rows12", "weighted_rows16"]

WIDTH = 8  # channels per call (float64 lanes)
CORNERS = 16  # the corners of a 4-D multilinear cell


def _weighted_rows(widths: tuple[int, ...]):
    """The intrinsic summing adjacent vectors of ``widths`` channels (module docstring)."""
    n_channels = sum(widths)
    name = f"weighted_rows{n_channels}"

    def typer(typingctx, data, nodes, w, col, acc, dst):
        if not (isinstance(data, types.Array) and data.ndim == 2 and data.layout == "C"
                and data.dtype == types.float64):
            raise TypeError(f"{name}: data must be a C-contiguous 2-D float64 array")
        for arg, arr in (("nodes", nodes), ("w", w), ("acc", acc)):
            if not (isinstance(arr, types.Array) and arr.ndim == 1):
                raise TypeError(f"{name}: {arg} must be a 1-D array")
        if w.dtype != types.float64 or acc.dtype != types.float64 or not isinstance(
                nodes.dtype, types.Integer):
            raise TypeError(f"{name}: w, acc float64 and nodes integer")
        sig = types.void(data, nodes, w, col, acc, dst)

        def codegen(context, builder, signature, args):
            dty, nty, wty, cty, aty, sty = signature.args
            table = context.make_array(dty)(context, builder, args[0])
            corners = context.make_array(nty)(context, builder, args[1])
            weights = context.make_array(wty)(context, builder, args[2])
            accum = context.make_array(aty)(context, builder, args[4])
            column = context.cast(builder, args[3], cty, types.intp)
            start = context.cast(builder, args[5], sty, types.intp)
            vecs = [ir.VectorType(ir.DoubleType(), n) for n in widths]
            i32 = ir.IntType(32)
            masks = [ir.Constant(ir.VectorType(i32, n), [0] * n) for n in widths]
            undef = ir.Constant(ir.VectorType(ir.DoubleType(), 1), ir.Undefined)
            offsets = [ir.Constant(cgutils.intp_t, sum(widths[:c])) for c in range(len(widths))]

            def item(aryty, ary, index):
                return cgutils.get_item_pointer(context, builder, aryty, ary, index,
                                                wraparound=False)

            totals = [ir.Constant(vec, [0.0] * vec.count) for vec in vecs]
            for k in range(CORNERS):  # corner by corner, every chunk's sum one step on
                kk = ir.Constant(cgutils.intp_t, k)
                node = context.cast(builder, builder.load(item(nty, corners, [kk])), nty.dtype,
                                    types.intp)
                one = builder.insert_element(undef, builder.load(item(wty, weights, [kk])),
                                             i32(0))
                for c, vec in enumerate(vecs):
                    wide = builder.shuffle_vector(one, undef, masks[c])
                    at = builder.add(column, offsets[c])
                    row = builder.load(builder.bitcast(item(dty, table, [node, at]),
                                                       vec.as_pointer()), align=8)
                    totals[c] = builder.fadd(totals[c], builder.fmul(wide, row))
            for c, vec in enumerate(vecs):
                to = builder.add(start, offsets[c])
                builder.store(totals[c], builder.bitcast(item(aty, accum, [to]),
                                                         vec.as_pointer()), align=8)
            return context.get_dummy_value()

        return sig, codegen

    typer.__name__ = typer.__qualname__ = name
    typer.__doc__ = (f"acc[dst:dst+{n_channels}] = sum_k w[k] * data[nodes[k], "
                     f"col:col+{n_channels}], k = 0..15 in order.")
    return intrinsic(typer)


weighted_rows8 = _weighted_rows((WIDTH,))
weighted_rows12 = _weighted_rows((WIDTH, WIDTH // 2))
weighted_rows16 = _weighted_rows((WIDTH, WIDTH))
