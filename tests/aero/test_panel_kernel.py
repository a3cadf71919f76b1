"""The compiled influence kernel (aero.panel.projected_influence) against Biot-Savart.

References: the velocity at the centre of a square vortex ring of side a and strength
Gamma, |V| = 2 sqrt(2) Gamma / (pi a) along the ring's axis (four straight segments,
Gamma/(4 pi h) (cos t1 - cos t2) each with h = a/2, t = 45 and 135 deg; Katz & Plotkin,
Low-Speed Aerodynamics, Eq. 2.68); a semi-infinite leg, Gamma (1 + cos t)/(4 pi h) at
distance h (Gamma/(4 pi h) abeam its start). Cores are zero here. And internal
consistency: projections on one, two or three directions per point are the same numbers,
and the kernel compiled in a process gives the bits of the same kernel loaded from numba's
cache.
"""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from aero.panel import SegmentTable, _packed, ring_influence

A = 0.8  # ring side, m


def _ring() -> SegmentTable:
    """One square ring A(0,0,0) -> B(0,a,0) -> C(-a,a,0) -> D(-a,0,0) -> A, no legs."""
    c = np.array([[0.0, 0.0, 0.0], [0.0, A, 0.0], [-A, A, 0.0], [-A, 0.0, 0.0]])
    return SegmentTable(c, np.roll(c, -1, axis=0), np.zeros(4), np.zeros((0, 3)),
                        np.zeros((0, 3)), np.zeros(0), np.array([[0, 1, 2, 3]]),
                        np.ones((1, 4)), -np.ones((1, 2), dtype=np.int64), np.zeros((1, 2)))


def _leg() -> SegmentTable:
    """One semi-infinite leg from the origin along -x (a ring with only that leg)."""
    z = np.zeros((0, 3))
    return SegmentTable(z, z, np.zeros(0), np.zeros((1, 3)), np.array([[-1.0, 0.0, 0.0]]),
                        np.zeros(1), -np.ones((1, 4), dtype=np.int64), np.zeros((1, 4)),
                        np.array([[0, -1]]), np.array([[1.0, 0.0]]))


def _velocity(table, points):
    pts = np.ascontiguousarray(np.asarray(points, float).T)
    dirs = np.ascontiguousarray(np.broadcast_to(np.eye(3)[:, :, None], (3, 3, pts.shape[1])))
    return ring_influence(pts, dirs, _packed(table))[0].T  # (M, 3)


def test_square_ring_centre_velocity():
    v = _velocity(_ring(), [[-A / 2, A / 2, 0.0]])[0]
    # A -> B along +y, B -> C along -x, ...: circulation about -z by the right-hand rule
    np.testing.assert_allclose(np.abs(v[2]), 2.0 * np.sqrt(2.0) / (np.pi * A), rtol=1e-12)
    np.testing.assert_allclose(v[:2], 0.0, atol=1e-14)


def test_semi_infinite_leg_abeam_its_start():
    h = 0.3
    v = _velocity(_leg(), [[0.0, h, 0.0], [-50.0, h, 0.0]])
    # abeam the start: half the infinite line's Gamma / (2 pi h), along d x r = -z
    np.testing.assert_allclose(v[0], [0.0, 0.0, -1.0 / (4.0 * np.pi * h)], atol=1e-14)
    # far downstream: nearly the whole infinite line (1 + cos t)/(4 pi h), cos t = 50/|r|
    far = (1.0 + 50.0 / np.hypot(50.0, h)) / (4.0 * np.pi * h)
    np.testing.assert_allclose(v[1], [0.0, 0.0, -far], rtol=1e-12)


def test_one_two_and_three_directions_agree():
    rng = np.random.default_rng(2)
    pts = rng.normal(0.0, 0.6, (37, 3))  # more than one block of points
    d = rng.normal(size=(2, 37, 3))
    d /= np.linalg.norm(d, axis=2, keepdims=True)
    table = _ring()
    v = _velocity(table, pts)
    p = np.ascontiguousarray(pts.T)
    packed = _packed(table)
    one = ring_influence(p, np.ascontiguousarray(d[:1].transpose(0, 2, 1)), packed)
    two = ring_influence(p, np.ascontiguousarray(d.transpose(0, 2, 1)), packed)
    np.testing.assert_allclose(one[0, 0], np.sum(v * d[0], axis=1), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(two[0, 1], np.sum(v * d[1], axis=1), rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(two[0, 0], one[0, 0], rtol=1e-14, atol=1e-16)


# a process that compiles the kernel, then one that loads it from the same cache: the same
# bits for one, two and three directions per point (the mesh's and wakes' normal wash, the
# bound velocities, the wing's induced velocity at the discs)
_CACHED_SCRIPT = """
import sys, numpy as np
from aero import kernel_cache, panel
from aero.cases import reference_edges
from aero.mesh import Grid, build_mesh
from twing_sim.vehicle.model import load_vehicle
out = [kernel_cache.compile_pending(panel.projected_influence)]
geometry = load_vehicle("twing").aero
mesh = build_mesh(geometry, Grid.parse("coarse"), (), reference_edges(geometry))
system = panel.PanelSystem.build(mesh, np.array([0.98, 0.0, 0.2]) / np.hypot(0.98, 0.2))
rng = np.random.default_rng(7)
pts = np.ascontiguousarray(np.array([p.position_m for p in geometry.propellers]).T)
for n_dir in (1, 2, 3):
    d = rng.normal(size=(n_dir, 3, pts.shape[1]))
    out.append(panel.ring_influence(pts, np.ascontiguousarray(d), system.terms))
np.savez(sys.argv[1], *out[1:])
print(out[0])
"""


def test_compiled_and_cached_kernel_give_the_same_bits(tmp_path):
    """The kernel compiled in a process and loaded from numba's cache by the next give the
    same bits. They did not for three directions (the wing's velocity at the discs: 2e-16 in
    one component) while a loop ran over the directions: a database built in a fresh cache
    differed from every later one (docs/performance.md, 2026-12-22). More directions than
    three are refused by name."""
    root = Path(__file__).resolve().parents[2]
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "NUMBA_NUM_THREADS": "1", "PYTHONPATH": str(root)}
    runs = []
    for name in ("compiled", "cached"):
        done = subprocess.run([sys.executable, "-c", _CACHED_SCRIPT, str(tmp_path / name)],
                              env=env, cwd=root, capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, done.stderr
        with np.load(tmp_path / f"{name}.npz") as saved:
            runs.append((done.stdout.strip(), [saved[f"arr_{k}"] for k in range(3)]))
    assert [pending for pending, _ in runs] == ["True", "False"]
    for n_dir, (a, b) in enumerate(zip(runs[0][1], runs[1][1], strict=True), start=1):
        assert a.shape == (len(b), n_dir, 2) and np.array_equal(a, b), f"{n_dir} directions"
    with pytest.raises(ValueError, match="4 directions per point; the kernel projects on 1, 2"):
        ring_influence(np.zeros((3, 2)), np.zeros((4, 3, 2)), _packed(_ring()))
