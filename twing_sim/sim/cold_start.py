"""The cold-start notice: one stderr line when a path users wait on is about to compile the
plant kernels (a first ``step()`` that compiles for ~a minute would look hung), nothing when
numba's on-disk cache has them. Checked against the kernel the path will call first
(``Simulator`` checks its serial or parallel step kernel; ``compile_pending`` is
``aero.kernel_cache``'s, which the database build's notice uses too)."""

from __future__ import annotations

import sys

from aero.kernel_cache import compile_pending

__all__ = ["COLD_COMPILE_S", "compile_notice", "compile_pending"]

#: Seconds of the plant kernels' first compilation on a 2-core AMD EPYC (the first env step's
#: ~40-47 s CPU, 2026-12-20, lightly loaded: ``benchmarks/bench_cold_start.py``).
COLD_COMPILE_S = 40


def compile_notice(dispatcher, what: str = "the plant kernels",
                   seconds: float = COLD_COMPILE_S) -> bool:
    """One stderr line, "twing-sim: compiling the plant kernels (first run only, ~N s)",
    when ``compile_pending(dispatcher)``: a first step that compiles would look hung.
    Returns whether it printed."""
    if not compile_pending(dispatcher):
        return False
    print(f"twing-sim: compiling {what} (first run only, ~{seconds:.0f} s)", file=sys.stderr,
          flush=True)
    return True
