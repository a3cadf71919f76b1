"""Cold start: seconds from a fresh Python process to the first env step and to the first
scenario step, in a throw-away numba cache (what a fresh install pays once), then again in
the same cache (warm: what every later process pays).

Paths, each in its own subprocess (``python -c``, this checkout first on ``PYTHONPATH``):
``env``: ``import gymnasium, twing_sim.envs``, ``gymnasium.make("twing_sim.envs:twing_sim/
Hover-v0")``, ``reset(seed=0)``, one ``step`` of the hover trim action; ``scenario``:
``scenarios.runner.run_scenario("hover-crosswind")`` up to its first controller update (set-up,
trim, controller design and the first 4 ms steps); ``vector`` (not in the default ``--paths``):
``twing_sim.envs.vector.hover_vector(256)``, ``reset(seed=0)``, one step of zero actions (the
parallel run: groups of sub-envs on threads); ``solver`` (not in the default
``--paths``): a database worker's first condition (one numba and one BLAS thread,
``aero.database.solve_conditions`` of one medium-grid condition: the solver kernels'
compile). The env, scenario and vector paths on one aero database (``--db FILE``,
default the test database, built or found first, outside the timing: the compiled code does
not depend on the grid), so the figures are numba's compilation and loading, not a database
build. ``NUMBA_CACHE_DIR`` is a fresh temporary folder per repeat (``--repeat``, median);
the cold run compiles into it, the warm run after it loads from it. Wall seconds (the load
of a shared machine inflates them: the table gives the child's CPU seconds too) and each
path's stderr lines that name compilation, and numba's own account of the child (its
``numba:compile`` events): how many compiles, their seconds, and the functions of the project
compiled a second time in the process (another signature: an int literal or a read-only array
where another call passed an int64 or a writeable one), with their exclusive seconds, and the
lines of LLVM IR of every module numba hands LLVM to optimise (the compile work itself: the
same in every run, where the seconds swing with the machine), and where the cold run's compile
time goes: numba's typing, its lowering to LLVM IR (LLVM's share taken out), its other passes,
and LLVM's function passes, module passes, machine code and IR parsing (each pass's seconds
exclusive of the compiles nested in it; numba's internals, measured where they exist).
The simulator compiles its step kernel in a helper process (``twing_sim.sim.cold_start.
compile_ahead``) while the path goes on: the compile counts, IR lines and time split are the
path's own process's, "helper" is the helpers' CPU seconds, and a cold run says when the
helper's child started and how long the first step waited for it (> 0: the helper is the
critical path; 0: the path's own process is); ``--helper off`` runs without
it, ``--helper both`` each path with and without it, alternately (``PATH-nohelper``).
Target (issue 17): cold <= 15 s to each first step.

    python benchmarks/bench_cold_start.py [--db FILE] [--repeat 1] [--paths env,scenario[,solver]]
        [--helper on|off|both]

Prints a table, then one JSON line: {"benchmark": "cold_start", "figures": {...}, "peer": null}
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from aero.threads import single_thread_env  # noqa: E402
from twing_sim.database import cache as aero_cache  # noqa: E402
from twing_sim.sim.cold_start import HELPER_ENV  # noqa: E402

# Each child prints one JSON line last: its phases (s from its start), CPU seconds and what
# numba compiled (its "numba:compile" events: how many, their seconds, and the compiles of a
# project function compiled before in the process, with their exclusive seconds).
_CHILD_HEAD = """
import json, os, resource, sys, time
t0 = time.perf_counter()
phases = {}
def mark(name):
    phases[name] = round(time.perf_counter() - t0, 3)
from numba.core import event as _event
_compiles = _event.RecordingListener()
_event.register("numba:compile", _compiles)
_ir = {"lines": 0}
try:  # the size of every module LLVM optimises: its work, unlike seconds, the same each run
    from numba.core.codegen import CPUCodeLibrary as _Library
    _optimize = _Library._optimize_final_module
    def _counted(self):
        _ir["lines"] += str(self._final_module).count("\\n")
        _optimize(self)
    _Library._optimize_final_module = _counted
except (ImportError, AttributeError):  # numba's internals moved: no count
    _ir["lines"] = None
# where the compile time goes: numba's passes (exclusive of the compiles nested in them) and
# LLVM's share of them (function passes, module passes, machine code, parsing the IR text)
_split = {}
try:
    from numba.core import compiler_machinery as _machinery
    _run_pass = _machinery.PassManager._runPass
    _pass_stack = []
    def _timed_pass(self, index, pss, state):
        start = time.perf_counter()
        _pass_stack.append(0.0)
        try:
            return _run_pass(self, index, pss, state)
        finally:
            dt, nested = time.perf_counter() - start, _pass_stack.pop()
            _split[pss.name()] = _split.get(pss.name(), 0.0) + dt - nested
            if _pass_stack:
                _pass_stack[-1] += dt
    _machinery.PassManager._runPass = _timed_pass
    from numba.core import codegen as _codegen
    def _timed(owner, attr, key):
        real = getattr(owner, attr)
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return real(*args, **kwargs)
            finally:
                _split[key] = _split.get(key, 0.0) + time.perf_counter() - start
        setattr(owner, attr, timed)
    _timed(_Library, "_optimize_functions", "llvm_function_passes")
    _timed(_Library, "_optimize_final_module", "llvm_module_passes")
    _timed(_Library, "_finalize_final_module", "llvm_machine_code")
    _timed(_codegen.ll, "parse_assembly", "llvm_parse_ir")
except (ImportError, AttributeError, NameError):  # numba's internals moved: no split
    _split = None
# the compile helper as this process sees it: when its child started (s from the start) and
# how long the first step waited for it (the helper is the critical path where that is > 0)
_helper = {"spawned_s": None, "wait_s": 0.0}
try:
    from twing_sim.sim import cold_start as _cold_start
    _spawn_child = _cold_start._spawn
    def _spawned(module):
        if _helper["spawned_s"] is None:
            _helper["spawned_s"] = round(time.perf_counter() - t0, 3)
        return _spawn_child(module)
    _cold_start._spawn = _spawned
    _wait_child = _cold_start.CompileHelper.wait
    def _waited(self, *args, **kwargs):
        start = time.perf_counter()
        try:
            return _wait_child(self, *args, **kwargs)
        finally:
            _helper["wait_s"] += time.perf_counter() - start
    _cold_start.CompileHelper.wait = _waited
except (ImportError, AttributeError):  # no helper module (another checkout): no figures
    _helper = None
"""
_CHILD_TAIL = """
def _compile_figures(buffer, project=("aero", "twing_sim", "controllers", "scenarios")):
    stack, seen, out = [], set(), {"compiles": 0, "compile_s": 0.0, "repeats": [],
                                   "repeat_s": 0.0}
    for ts, e in buffer:
        if e.is_start:
            d = e.data.get("dispatcher") if isinstance(e.data, dict) else None
            f = getattr(d, "py_func", None)
            stack.append([f"{getattr(f, '__module__', '?')}.{getattr(f, '__qualname__', '?')}",
                          ts, 0.0])
            continue
        name, start, inner = stack.pop()
        dt = ts - start
        out["compiles"] += 1
        if stack:
            stack[-1][2] += dt
        else:
            out["compile_s"] += dt
        if name in seen and name.startswith(project):
            out["repeats"].append(name)
            out["repeat_s"] += dt - inner
        seen.add(name)
    out["compile_s"], out["repeat_s"] = round(out["compile_s"], 2), round(out["repeat_s"], 2)
    return out
def _time_split(split):
    if split is None:
        return None
    llvm = sum(v for k, v in split.items() if k.startswith("llvm_"))
    out = {k: round(v, 2) for k, v in split.items() if k.startswith("llvm_")}
    out["typing"] = round(split.get("nopython_type_inference", 0.0), 2)
    out["lowering_numba"] = round(split.get("native_lowering", 0.0) - llvm, 2)
    out["other_passes"] = round(sum(v for k, v in split.items() if not k.startswith("llvm_")
                                    and k not in ("nopython_type_inference",
                                                  "native_lowering")), 2)
    return out
ru = resource.getrusage(resource.RUSAGE_SELF)
rc = resource.getrusage(resource.RUSAGE_CHILDREN)  # the compile helpers, waited for
if _helper is not None:
    _helper["wait_s"] = round(_helper["wait_s"], 3)
print(json.dumps({"phases": phases, "cpu_s": round(ru.ru_utime + ru.ru_stime, 3),
                  "helper_cpu_s": round(rc.ru_utime + rc.ru_stime, 3), "helper": _helper,
                  "ir_lines": _ir["lines"], "split": _time_split(_split),
                  **_compile_figures(_compiles.buffer)}))
"""
CHILDREN = {
    "env": """
import gymnasium
import twing_sim.envs  # noqa: F401
mark("import")
env = gymnasium.make("twing_sim.envs:twing_sim/Hover-v0", database=sys.argv[1])
mark("make")
obs, _ = env.reset(seed=0)
mark("reset")
env.step(env.action_space.sample() * 0.0)
mark("first_step")
""",
    "vector": """
import numpy as np
from twing_sim.envs.vector import hover_vector
mark("import")
env = hover_vector(256, database=sys.argv[1])
mark("make")
obs, _ = env.reset(seed=0)
mark("reset")
env.step(np.zeros((256,) + env.single_action_space.shape))
mark("first_step")
""",
    "scenario": """
from scenarios.runner import run_scenario
mark("import")
class FirstStep(Exception):
    pass
def progress(i, n):
    raise FirstStep
try:
    run_scenario("hover-crosswind", database=sys.argv[1], progress=progress)
except FirstStep:
    pass
mark("first_step")
""",
    "solver": """
import numpy as np
from aero import database as D
from aero.cases import CaseSettings
from twing_sim.database.cache import load_envelope
from twing_sim.vehicle.model import load_vehicle
mark("import")
geometry = load_vehicle("twing").aero
envelope = load_envelope("default").envelope
settings = CaseSettings(grid="medium", deflections_rad=tuple(envelope.deflections_rad))
job = D.Job("cold", geometry, settings, D.deflection_axis(geometry, settings))
D.solve_conditions(job, np.array([[10.0, 0.3, 0.1, 0.57]]))
mark("first_step")
""",
}
#: Environment of a path's child beyond the cache: the solver path is a database worker's.
CHILD_ENV = {"solver": single_thread_env()}


def run_child(path: str, db: Path | None, cache_dir: Path, helper: bool = True) -> dict:
    """One subprocess of ``path`` in the numba cache ``cache_dir`` (``helper``: with the
    simulator's compile helper): its wall seconds to the end, phases, CPU seconds (its own
    and its helpers') and the stderr lines that mention compiling."""
    env = {**os.environ, **CHILD_ENV.get(path, {}), "NUMBA_CACHE_DIR": str(cache_dir),
           "PYTHONPATH": os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]),
           HELPER_ENV: "1" if helper else "0"}
    code = _CHILD_HEAD + CHILDREN[path] + _CHILD_TAIL
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-c", code, str(db or "")], capture_output=True,
                          text=True, env=env, timeout=900, cwd=tempfile.gettempdir())
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{path}: exit {done.returncode}\n{done.stderr[-3000:]}")
    doc = json.loads(done.stdout.strip().splitlines()[-1])
    doc["wall_s"] = round(wall, 3)
    doc["notices"] = [line for line in done.stderr.splitlines() if "compil" in line]
    return doc


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--db", type=Path, help="aero database (default: the test database)")
    ap.add_argument("--repeat", type=int, default=1, help="fresh caches per path (median)")
    ap.add_argument("--paths", default="env,scenario")
    ap.add_argument("--helper", choices=("on", "off", "both"), default="on",
                    help="the simulator's compile helper process (both: each path with and "
                         "without it, alternately; the latter named PATH-nohelper)")
    args = ap.parse_args(argv)
    paths = args.paths.split(",")
    # the solver path solves its own condition: no database to build or find for it alone
    db = args.db or (aero_cache.test_database() if set(paths) - {"solver"} else None)
    modes = {"on": (True,), "off": (False,), "both": (True, False)}[args.helper]
    runs: dict[str, dict[str, list]] = {}
    for _ in range(args.repeat):
        for path in paths:  # alternately, each in its own fresh cache
            for helper in modes:
                name = path if helper or args.helper == "off" else f"{path}-nohelper"
                got = runs.setdefault(name, {"cold": [], "warm": []})
                with tempfile.TemporaryDirectory(prefix="twing-cold-") as tmp:
                    for kind in ("cold", "warm"):
                        got[kind].append(run_child(path, db, Path(tmp) / "numba", helper))
    figures, rows = {}, []
    for path in runs:
        for kind in ("cold", "warm"):
            docs = runs[path][kind]
            wall = statistics.median(d["wall_s"] for d in docs)
            cpu = statistics.median(d["cpu_s"] for d in docs)
            first = statistics.median(d["phases"]["first_step"] for d in docs)
            figures[f"{path}_{kind}_wall_s"] = round(wall, 2)
            figures[f"{path}_{kind}_cpu_s"] = round(cpu, 2)
            helper_cpu = statistics.median(d.get("helper_cpu_s", 0.0) for d in docs)
            figures[f"{path}_{kind}_helper_cpu_s"] = round(helper_cpu, 2)
            figures[f"{path}_{kind}_first_step_s"] = round(first, 2)
            figures[f"{path}_{kind}_compiles"] = statistics.median(d["compiles"] for d in docs)
            figures[f"{path}_{kind}_repeated_compiles"] = statistics.median(
                len(d["repeats"]) for d in docs)
            figures[f"{path}_{kind}_compile_s"] = round(statistics.median(
                d["compile_s"] for d in docs), 2)
            lines = [d["ir_lines"] for d in docs if d["ir_lines"] is not None]
            figures[f"{path}_{kind}_llvm_ir_lines"] = statistics.median(lines) if lines else None
            helpers = [d["helper"] for d in docs if d.get("helper")]
            if kind == "cold" and helpers:  # when the child started, the first step's wait
                spawned = [h["spawned_s"] for h in helpers if h["spawned_s"] is not None]
                figures[f"{path}_cold_helper_spawned_s"] = round(statistics.median(
                    spawned), 2) if spawned else None
                figures[f"{path}_cold_helper_wait_s"] = round(statistics.median(
                    h["wait_s"] for h in helpers), 2)
            splits = [d["split"] for d in docs if d.get("split")]
            if kind == "cold" and splits:
                for key in splits[0]:
                    figures[f"{path}_cold_{key}_s"] = round(statistics.median(
                        d[key] for d in splits), 2)
            rows.append((path, kind, wall, cpu, helper_cpu, docs[-1]))
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    figures["load_average_1min"] = round(load, 2)
    name = db.name if db else "none"
    print(f"Cold start in a throw-away numba cache (database {name}; median of "
          f"{args.repeat}; load average {load:.2f} on {os.cpu_count()} cores)")
    print(f"  {'path':<18}{'cache':<7}{'wall s':>8}{'cpu s':>8}{'helper':>8}{'compiles':>10}"
          f"{'compile s':>11}{'IR lines':>10}  phases (s from the start)")
    for path, kind, wall, cpu, helper_cpu, doc in rows:
        text = ", ".join(f"{k} {v:.1f}" for k, v in doc["phases"].items())
        print(f"  {path:<18}{kind:<7}{wall:>8.1f}{cpu:>8.1f}{helper_cpu:>8.1f}"
              f"{doc['compiles']:>10}{doc['compile_s']:>11.1f}{doc['ir_lines'] or 0:>10}  "
              f"{text}")
        if doc["repeats"]:
            print(f"  {'':<25}compiled again ({doc['repeat_s']:.1f} s): "
                  f"{', '.join(sorted(set(doc['repeats'])))}")
        helper = doc.get("helper")
        if kind == "cold" and helper and helper["spawned_s"] is not None:
            print(f"  {'':<25}helper: its child started at {helper['spawned_s']:.1f} s, the "
                  f"first step waited {helper['wait_s']:.1f} s for it")
        if kind == "cold" and doc.get("split"):
            print(f"  {'':<25}compile time split (s): " + ", ".join(
                f"{k} {v:.1f}" for k, v in doc["split"].items()))
        for line in doc["notices"]:
            print(f"  {'':<25}stderr: {line}")
    print("  target: cold <= 15 s to each first step")
    print(json.dumps({"benchmark": "cold_start", "figures": figures, "peer": None}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
