"""The cold start (twing_sim/sim/cold_start.py): the notice (``compile_pending``,
``compile_notice``), a line on stderr exactly when calling a cached kernel will compile; the
compile helper (``compile_ahead``), a child process compiling a kernel into numba's disk cache,
which the calling process then loads instead of compiling."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

MODULE = """
import numba

@numba.njit(cache=True)
def twice(x):
    return 2.0 * x
"""

CHILD = """
import contextlib, io, json, numba
from twing_sim.sim.cold_start import compile_notice, compile_pending
import tiny_kernel as m
err = io.StringIO()
with contextlib.redirect_stderr(err):
    printed = compile_notice(m.twice, "the tiny kernel", 3)
    pending = compile_pending(m.twice)
    m.twice(1.0)
    after = compile_pending(m.twice)  # compiled in this process
    reloaded = compile_pending(numba.njit(cache=True)(m.twice.py_func))  # on disk now
    again = compile_notice(m.twice, "the tiny kernel", 3)
print(json.dumps({"printed": printed, "pending": pending, "after": after,
                  "reloaded": reloaded, "again": again, "stderr": err.getvalue()}))
"""


def test_the_notice_is_printed_only_when_a_kernel_will_compile(tmp_path):
    (tmp_path / "tiny_kernel.py").write_text(MODULE, encoding="utf-8")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    done = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True,
                          env=env, timeout=300, check=True)
    doc = json.loads(done.stdout.strip().splitlines()[-1])
    assert doc["printed"] is True and doc["pending"] is True
    assert doc["after"] is False and doc["reloaded"] is False and doc["again"] is False
    assert doc["stderr"] == ("twing-sim: compiling the tiny kernel (first run only, ~3 s)\n")


HELPER_CHILD = """
import json, os, numba
from twing_sim.sim.cold_start import compile_ahead, compile_pending
import tiny_kernel as m
helper = compile_ahead(m.twice, (numba.float64,))
joined = compile_ahead(m.twice, (numba.float64,)) is helper  # the same kernel: one helper
ok = helper.wait()
pending_after = compile_pending(m.twice)  # the child's entry is on disk
value = m.twice(1.5)
hits = sum(m.twice.stats.cache_hits.values())
misses = sum(m.twice.stats.cache_misses.values())
again = compile_ahead(m.twice, (numba.float64,))  # nothing left to compile
os.environ["TWING_SIM_COMPILE_HELPER"] = "0"
off = compile_ahead(m.twice, (numba.int64,))  # turned off
print(json.dumps({"ok": ok, "joined": joined, "pending_after": pending_after, "value": value,
                  "hits": hits, "misses": misses, "again": again is None,
                  "off": off is None}))
"""


def test_the_helper_compiles_what_the_process_then_loads(tmp_path):
    if len(getattr(os, "sched_getaffinity", lambda _: range(os.cpu_count() or 1))(0)) < 2:
        pytest.skip("one CPU: compile_ahead starts no helper")
    (tmp_path / "tiny_kernel.py").write_text(MODULE, encoding="utf-8")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    env.pop("TWING_SIM_COMPILE_HELPER", None)
    done = subprocess.run([sys.executable, "-c", HELPER_CHILD], capture_output=True, text=True,
                          env=env, timeout=300, check=True)
    doc = json.loads(done.stdout.strip().splitlines()[-1])
    assert doc["ok"] and doc["joined"] and not doc["pending_after"]
    assert doc["value"] == 3.0
    assert doc["hits"] == 1 and doc["misses"] == 0  # loaded, not compiled, in the parent
    assert doc["again"] and doc["off"]
