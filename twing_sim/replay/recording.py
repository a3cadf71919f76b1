"""rerun replay of flights: the one module that imports rerun (``rerun-sdk``, minor version
pinned in pyproject.toml: its API moves between releases; imported lazily, so ``import
twing_sim`` stays light).

``log_to_rrd(log, vehicle, path)`` turns a flight log (``Simulator.log()`` or
``flight_log.load_log(path)[0]``) into an ``.rrd`` file (written to a temporary name and
renamed); ``LiveRecorder(path, vehicle)`` writes one while a simulation runs (``record(sim)``
every N steps, or ``append(log_chunk)``); ``read_rrd(path)`` reads one back with rerun's own
reader (``rerun.chunk.RrdReader``); ``open_viewer(path)`` shows one. A batch log shows one
vehicle (``vehicle_index``).

Timeline: ``sim_time``, a duration: the log's ``t_s`` (rerun stores integer nanoseconds).

Entities (world frame ENU, ``RIGHT_HAND_Z_UP``; see :mod:`twing_sim.replay.model` for the
NED -> ENU conversion and the xyzw quaternion order):

- ``world/vehicle``: Transform3D per step (position ENU of the CG, attitude body -> ENU);
  its children are in body FRD about the CG: ``world/vehicle/<part>`` static meshes
  (surfaces, body), ``world/vehicle/controls/<surface>`` meshes whose Transform3D per step
  rotates them about their hinge by the logged deflection, ``world/vehicle/propellers/<p>``
  discs, ``world/vehicle/slipstreams/<p>`` tubes, ``world/vehicle/aero_force`` (arrow from
  the CG) and ``world/vehicle/thrust/<p>`` (arrow from the disc; only with a database, see
  ``model.PropellerThrust``: the plant's lookup of each propeller's force). Forces are drawn
  at ``force_scale_m_per_N`` = half the vehicle's size per weight; ``world/wind`` the wind
  at the vehicle (ENU) at ``WIND_SCALE_M_PER_MPS``.
- ``world/trajectory``: the path flown so far (ENU), a line strip per keyframe
  (every ``TRAIL_PERIOD_S`` of sim time and at the end of each live append), at most
  ``TRAIL_POINTS`` points (evenly thinned, the latest point always kept).
- ``world/ground``: a static 1 m grid on the ground plane z_NED = 0 around the start.
- ``plots/...``: time series (Scalars) of the log's values, SI, except angles for people:
  ``position_ned_m``, ``velocity_ned_mps``, ``attitude/quat_body_to_ned_wxyz``,
  ``attitude/euler_zyx_deg`` (roll, pitch, yaw), ``omega_body_radps``,
  ``controls/throttle`` (commanded and effective per engine), ``controls/surfaces_deg``
  (commanded and actual per surface), ``rpm``, ``forces/aero_force_body_N``,
  ``forces/aero_moment_body_Nm``, ``forces/thrust_N`` (with a database), ``wind_ned_mps``,
  ``airspeed_mps`` (|v - wind|) and ``out_of_table`` (clamped lookups per step).

Every series goes out with ``send_columns`` (one call per entity and chunk), not per-step
``log`` calls. The default blueprint: the 3-D view on the left over the attitude plots,
a grid of the other plots on the right.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np

from twing_sim.replay.model import (
    PropellerThrust,
    euler_zyx_deg,
    ned_to_enu,
    quat_body_to_enu_xyzw,
    vehicle_model,
)

__all__ = ["LiveRecorder", "default_blueprint", "log_to_rrd", "open_viewer", "read_rrd",
           "vehicle_log"]

APPLICATION_ID = "twing-sim"
TRAIL_PERIOD_S = 0.2
TRAIL_POINTS = 500
WIND_SCALE_M_PER_MPS = 0.1
GRAVITY_MPS2 = 9.80665
_PLOTS = ("position_ned_m", "velocity_ned_mps", "attitude/quat_body_to_ned_wxyz",
          "attitude/euler_zyx_deg", "omega_body_radps", "controls/throttle",
          "controls/surfaces_deg", "rpm", "forces/aero_force_body_N",
          "forces/aero_moment_body_Nm", "wind_ned_mps", "airspeed_mps", "out_of_table")


_F32_LIMIT = 1e30  # 3-D entities are float32 in rerun: a diverging log's values are clipped


def _f32(a) -> np.ndarray:
    return np.clip(a, -_F32_LIMIT, _F32_LIMIT)


def _rr():
    import rerun as rr  # noqa: PLC0415 (lazy: only replay needs rerun)

    return rr


def vehicle_log(log: dict, vehicle_index: int = 0) -> dict[str, np.ndarray]:
    """One vehicle's rows of a log: ``t_s`` (steps,), the rest (steps, k) (``state`` split
    into ``position_ned_m``, ``velocity_ned_mps``, ``quat_body_to_ned_wxyz``,
    ``omega_body_radps``). Accepts a single-vehicle ``Simulator.log()`` or a batch one."""
    t = np.asarray(log["t_s"])
    batch = t.ndim == 2
    if batch and not 0 <= vehicle_index < t.shape[1]:
        raise ValueError(f"vehicle_index = {vehicle_index}: the log has {t.shape[1]} vehicles")
    out = {}
    for key, a in log.items():
        a = np.asarray(a)
        a = a[:, vehicle_index] if batch else a
        out[key] = a if a.ndim == 1 and key in ("t_s", "out_of_table") else a.reshape(len(a), -1)
    x = out.pop("state")
    out.update(position_ned_m=x[:, 0:3], velocity_ned_mps=x[:, 3:6],
               quat_body_to_ned_wxyz=x[:, 6:10], omega_body_radps=x[:, 10:13])
    return out


# --------------------------------------------------------------------------- blueprint
def default_blueprint(thrust: bool = True):
    """3-D view and attitude plots on the left, the other plots in a grid on the right."""
    import rerun.blueprint as rrb  # noqa: PLC0415

    def ts(path, name):
        return rrb.TimeSeriesView(origin=f"plots/{path}", name=name)

    right = [ts("position_ned_m", "position NED (m)"), ts("velocity_ned_mps", "velocity NED (m/s)"),
             ts("omega_body_radps", "body rates (rad/s)"), ts("controls/throttle", "throttle"),
             ts("controls/surfaces_deg", "surfaces (deg)"), ts("rpm", "rpm"),
             ts("forces/aero_force_body_N", "aero force body (N)"),
             ts("forces/thrust_N" if thrust else "forces/aero_moment_body_Nm",
                "thrust (N)" if thrust else "aero moment body (N m)"),
             ts("wind_ned_mps", "wind NED (m/s)"), ts("airspeed_mps", "airspeed (m/s)")]
    left = rrb.Vertical(
        rrb.Spatial3DView(origin="world", name="vehicle (ENU)"),
        rrb.Horizontal(ts("attitude/euler_zyx_deg", "Euler ZYX (deg)"),
                       ts("attitude/quat_body_to_ned_wxyz", "quaternion body->NED (wxyz)")),
        row_shares=[3, 1])
    return rrb.Blueprint(rrb.Horizontal(left, rrb.Grid(*right, grid_columns=2),
                                        column_shares=[3, 2]),
                         rrb.TimePanel(timeline="sim_time"), collapse_panels=True)


# --------------------------------------------------------------------------- logging
class _Logger:
    """Sends a vehicle's static model once and chunks of its log (``vehicle_log`` form)."""

    def __init__(self, rec, vehicle, database=None) -> None:
        rr = _rr()
        self.rec, self.rr = rec, rr
        self.model = vehicle_model(vehicle)
        self.thrust = PropellerThrust(database) if database is not None else None
        if self.thrust is not None and self.thrust.propellers != vehicle.propeller_names:
            raise ValueError(f"database {database}: propellers {self.thrust.propellers} are "
                             f"not vehicle {vehicle.name!r}'s {vehicle.propeller_names}")
        self.force_scale_m_per_N = 0.5 * self.model.reference_length_m / (
            vehicle.mass.mass_kg * GRAVITY_MPS2)
        self.rows = 0
        self.trail = np.zeros((0, 3))
        self.next_trail_s = -np.inf
        self.surface_names = vehicle.surface_names
        self.prop_names = vehicle.propeller_names
        self._static()

    def _static(self) -> None:
        rr, rec, m = self.rr, self.rec, self.model
        rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        double = rr.components.MeshFaceRendering.DoubleSided
        for path, part in ([(f"world/vehicle/{p.name}", p) for p in m.parts]
                           + [(f"world/vehicle/controls/{c.name}", c) for c in m.controls]
                           + [(f"world/vehicle/propellers/{n}", d)
                              for n, d in zip(self.prop_names, m.discs, strict=True)]
                           + [(f"world/vehicle/slipstreams/{n}", s)
                              for n, s in zip(self.prop_names, m.slipstreams, strict=True)]):
            rec.log(path, rr.Mesh3D(vertex_positions=part.vertices_m,
                                    triangle_indices=part.triangles, albedo_factor=part.color,
                                    face_rendering=double), static=True)
        for c in m.controls:  # static hinge point; the rotation about it is per step
            rec.log(f"world/vehicle/controls/{c.name}",
                    rr.Transform3D.from_fields(translation=c.hinge_point_m), static=True)
        g = np.arange(-10.0, 10.5, 1.0)
        lines = [np.array([[a, g[0], 0.0], [a, g[-1], 0.0]]) for a in g] \
            + [np.array([[g[0], a, 0.0], [g[-1], a, 0.0]]) for a in g]
        rec.log("world/ground", rr.LineStrips3D(lines, radii=0.005, colors=(90, 90, 90)),
                static=True)
        names = {"position_ned_m": ["north", "east", "down"],
                 "velocity_ned_mps": ["north", "east", "down"],
                 "attitude/quat_body_to_ned_wxyz": ["w", "x", "y", "z"],
                 "attitude/euler_zyx_deg": ["roll", "pitch", "yaw"],
                 "omega_body_radps": ["p", "q", "r"],
                 "controls/throttle": [f"{k} {p}" for k in ("cmd", "effective")
                                       for p in self.prop_names],
                 "controls/surfaces_deg": [f"{k} {s}" for k in ("cmd", "actual")
                                           for s in self.surface_names],
                 "rpm": list(self.prop_names), "forces/aero_force_body_N": ["x", "y", "z"],
                 "forces/aero_moment_body_Nm": ["x", "y", "z"], "wind_ned_mps": ["n", "e", "d"],
                 "airspeed_mps": ["airspeed"], "out_of_table": ["clamped lookups"]}
        if self.thrust is not None:
            names["forces/thrust_N"] = list(self.prop_names)
        for key, labels in names.items():
            rec.log(f"plots/{key}", rr.SeriesLines(names=labels), static=True)

    def series(self, log: dict) -> dict[str, np.ndarray]:
        """The plotted (steps, k) arrays of a ``vehicle_log`` chunk, by entity under plots/."""
        wind = log["wind_ned_mps"]
        out = {"position_ned_m": log["position_ned_m"],
               "velocity_ned_mps": log["velocity_ned_mps"],
               "attitude/quat_body_to_ned_wxyz": log["quat_body_to_ned_wxyz"],
               "attitude/euler_zyx_deg": euler_zyx_deg(log["quat_body_to_ned_wxyz"]),
               "omega_body_radps": log["omega_body_radps"],
               "controls/throttle": np.hstack([log["cmd_throttle"], log["throttle_effective"]]),
               "controls/surfaces_deg": np.degrees(np.hstack([log["cmd_surfaces_rad"],
                                                              log["surface_deflection_rad"]])),
               "rpm": log["rpm"], "forces/aero_force_body_N": log["aero_force_body_N"],
               "forces/aero_moment_body_Nm": log["aero_moment_body_Nm"], "wind_ned_mps": wind,
               "airspeed_mps": np.linalg.norm(log["velocity_ned_mps"] - wind, axis=1)[:, None],
               "out_of_table": np.asarray(log["out_of_table"], dtype=np.float64)[:, None]}
        if self.thrust is not None:
            out["forces/thrust_N"] = self._thrust(log)
        return out

    def _thrust(self, log) -> np.ndarray:
        f = self.thrust.force_body_N(log["velocity_ned_mps"], log["wind_ned_mps"],
                                     log["quat_body_to_ned_wxyz"], log["throttle_effective"])
        axis = self.model.propeller_axis
        return np.einsum("spk,pk->sp", f, axis)  # along each thrust axis

    def append(self, log: dict) -> int:
        """Send a chunk of rows (``vehicle_log`` form); returns the rows sent."""
        rr, rec = self.rr, self.rec
        t = np.asarray(log["t_s"], dtype=np.float64)
        n = len(t)
        if n == 0:
            return 0
        idx = [rr.TimeColumn("sim_time", duration=t)]
        series = self.series(log)
        for key, values in series.items():
            rec.send_columns(f"plots/{key}", indexes=idx,
                             columns=rr.Scalars.columns(scalars=values))
        pos = _f32(ned_to_enu(log["position_ned_m"]))
        rec.send_columns("world/vehicle", indexes=idx, columns=rr.Transform3D.columns(
            translation=pos, quaternion=quat_body_to_enu_xyzw(log["quat_body_to_ned_wxyz"])))
        defl = log["surface_deflection_rad"]
        for c in self.model.controls:  # the hinge point is static (see _static)
            half = 0.5 * defl[:, c.index]
            quat = np.hstack([np.sin(half)[:, None] * c.hinge_axis, np.cos(half)[:, None]])
            rec.send_columns(f"world/vehicle/controls/{c.name}", indexes=idx,
                             columns=rr.Transform3D.columns(quaternion=quat))
        scale = self.force_scale_m_per_N
        rec.send_columns("world/vehicle/aero_force", indexes=idx, columns=rr.Arrows3D.columns(
            origins=np.zeros((n, 3)), vectors=_f32(scale * log["aero_force_body_N"])))
        if self.thrust is not None:
            thrust = series["forces/thrust_N"]
            for i, name in enumerate(self.prop_names):
                axis, centre = self.model.propeller_axis[i], self.model.propeller_centre_m[i]
                rec.send_columns(f"world/vehicle/thrust/{name}", indexes=idx,
                                 columns=rr.Arrows3D.columns(
                                     origins=np.tile(centre, (n, 1)),
                                     vectors=_f32(scale * thrust[:, i, None] * axis)))
        rec.send_columns("world/wind", indexes=idx, columns=rr.Arrows3D.columns(
            origins=pos, vectors=_f32(WIND_SCALE_M_PER_MPS * ned_to_enu(log["wind_ned_mps"]))))
        self._trail(pos, t, force_last=True)
        self.rows += n
        return n

    def _trail(self, pos: np.ndarray, t: np.ndarray, force_last: bool) -> None:
        rr = self.rr
        first = len(self.trail)
        self.trail = np.concatenate([self.trail, pos])
        keys = []
        k = int(np.searchsorted(t, self.next_trail_s - 1e-12))  # t is increasing
        while k < len(t):  # one pass per keyframe, not per step
            keys.append(k)
            self.next_trail_s = t[k] + TRAIL_PERIOD_S
            k = int(np.searchsorted(t, self.next_trail_s - 1e-12, side="left"))
        if force_last and (not keys or keys[-1] != len(t) - 1):
            keys.append(len(t) - 1)
        strips = []
        for k in keys:
            upto = first + k + 1
            # strictly increasing (a step >= 1 once upto > TRAIL_POINTS): no duplicates
            take = np.linspace(0, upto - 1, min(upto, TRAIL_POINTS)).astype(np.int64)
            strips.append(self.trail[take])
        self.rec.send_columns("world/trajectory", indexes=[
            rr.TimeColumn("sim_time", duration=t[keys])],
            columns=rr.LineStrips3D.columns(strips=strips).partition([1] * len(strips)))


def _recording(path: Path, blueprint):
    rr = _rr()
    rec = rr.RecordingStream(APPLICATION_ID)
    rec.save(path, default_blueprint=blueprint)
    return rec


def _tmp_name(path: Path) -> Path:
    """The temporary name an .rrd is written under (its folder created if missing)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    return path.with_name(f".{path.name}.{os.getpid()}.tmp")


def log_to_rrd(log: dict, vehicle, path, *, database=None, vehicle_index: int = 0) -> Path:
    """Write ``log`` (a ``Simulator.log()`` or ``load_log`` dict) of ``vehicle`` (a loaded
    ``Vehicle``) to the ``.rrd`` file ``path`` (temporary name, then renamed). ``database``:
    an aero database file for the thrust arrows and plot (optional)."""
    path = Path(path)
    tmp = _tmp_name(path)
    try:
        rec = _recording(tmp, default_blueprint(thrust=database is not None))
        logger = _Logger(rec, vehicle, database)
        logger.append(vehicle_log(log, vehicle_index))
        rec.flush()
        rec.disconnect()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


class LiveRecorder:
    """Record a run into ``path`` (``.rrd``) as it goes: call ``record(sim)`` every N steps
    (it sends the log rows added since the last call) or ``append(log_chunk)``, then
    ``close()`` (or use it as a context manager): the file appears under its name only then,
    complete (it is written to a temporary name meanwhile). Needs ``Simulator(record=True)``.
    """

    def __init__(self, path, vehicle, *, database=None, vehicle_index: int = 0) -> None:
        self.path = Path(path)
        self._tmp = _tmp_name(self.path)
        self.vehicle_index = vehicle_index
        self._rec = _recording(self._tmp, default_blueprint(thrust=database is not None))
        self._logger = _Logger(self._rec, vehicle, database)
        self._closed = False

    @property
    def rows(self) -> int:
        """Log rows sent so far."""
        return self._logger.rows

    def append(self, log_chunk: dict) -> int:
        """Send new log rows (a ``Simulator.log()``-shaped dict of just those rows)."""
        if self._closed:
            raise RuntimeError(f"LiveRecorder({self.path}) is closed")
        return self._logger.append(vehicle_log(log_chunk, self.vehicle_index))

    def record(self, sim) -> int:
        """Send the rows ``sim`` logged since the last call; returns how many."""
        if sim.steps < self.rows:
            raise ValueError(f"LiveRecorder({self.path}): the simulator has {sim.steps} steps "
                             f"but {self.rows} were recorded (was it reset?)")
        if not sim.record:
            raise ValueError("LiveRecorder.record needs a Simulator with record=True")
        if sim.steps == self.rows:
            return 0
        return self.append(sim.log(start=self.rows))

    def close(self) -> Path:
        """Flush, finish the file and move it to ``path``."""
        if not self._closed:
            self._closed = True
            self._rec.flush()
            self._rec.disconnect()
            os.replace(self._tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the recording (no file is left)."""
        if not self._closed:
            self._closed = True
            self._rec.disconnect()
            self._tmp.unlink(missing_ok=True)

    def __enter__(self) -> LiveRecorder:
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        # an interrupted or diverged run still leaves what it recorded: the log is the record
        self.close()


# --------------------------------------------------------------------------- reading
def _flatten(col) -> tuple[np.ndarray, np.ndarray]:
    """An Arrow column of (nested) lists -> (flat values, flat values per row)."""
    import pyarrow as pa  # noqa: PLC0415

    col = col.combine_chunks() if isinstance(col, pa.ChunkedArray) else col
    start, stop = np.arange(len(col)), np.arange(1, len(col) + 1)
    while True:
        if pa.types.is_fixed_size_list(col.type):
            size = col.type.list_size
            start, stop = start * size, stop * size
        elif pa.types.is_list(col.type) or pa.types.is_large_list(col.type):
            off = np.asarray(col.offsets)
            off = off - off[0]
            start, stop = off[start], off[stop]
        else:
            break
        col = col.flatten()
    if pa.types.is_duration(col.type) or pa.types.is_timestamp(col.type):
        col = col.cast(pa.int64())
    return col.to_numpy(zero_copy_only=False), stop - start


def read_rrd(path) -> dict[str, dict[str, np.ndarray]]:
    """The recording in an ``.rrd`` file, read with ``rerun.chunk.RrdReader``: per entity
    path, its columns (``sim_time`` in ns and each component as ``Archetype:field``) as
    numpy arrays, temporal rows sorted by ``sim_time`` (static components: their one row).
    A component's array is (rows, k) when every row has k values, else flat."""
    from rerun.chunk import RrdReader  # noqa: PLC0415

    parts: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch()
        ent = parts.setdefault(chunk.entity_path.lstrip("/"), {})
        for name in batch.schema.names:
            if name.startswith("rerun.controls"):
                continue
            ent.setdefault(name, []).append(_flatten(batch.column(name)))
    out = {}
    for ent, cols in parts.items():
        table = {}
        for name, pieces in cols.items():
            values = np.concatenate([v for v, _ in pieces])
            lengths = np.concatenate([n for _, n in pieces])
            if len(lengths) and np.all(lengths == lengths[0]) and lengths[0] > 1:
                values = values.reshape(len(lengths), -1)
            table[name] = values
        if "sim_time" in table:
            order = np.argsort(table["sim_time"], kind="stable")
            table = {k: v[order] if len(v) == len(order) else v for k, v in table.items()}
        out[ent] = table
    return out


# --------------------------------------------------------------------------- viewer
def open_viewer(path, *, web: bool = False, wait: bool = False) -> subprocess.Popen:
    """Open an ``.rrd`` in rerun's native viewer, or with ``web`` in its web viewer (served
    from this machine; the command prints the address). ``wait``: until the viewer exits."""
    exe = shutil.which("rerun") or shutil.which("rerun", path=str(Path(sys.executable).parent))
    cmd = [exe] if exe else [sys.executable, "-m", "rerun"]
    cmd += (["--web-viewer"] if web else []) + [str(path)]
    proc = subprocess.Popen(cmd)
    if wait:
        proc.wait()
    return proc
