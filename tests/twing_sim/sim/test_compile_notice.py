"""The cold start (twing_sim/sim/cold_start.py): the notice (``compile_pending``,
``compile_notice``), a line on stderr exactly when calling a cached kernel will compile; the
compile helper (``spawn_helper``, ``compile_ahead``), a child process compiling a kernel into
numba's disk cache, which the calling process then loads instead of compiling."""

from __future__ import annotations

import json
import os
import pickle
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
from twing_sim.sim.cold_start import compile_ahead, compile_pending, spawn_helper
import tiny_kernel as m
spare = spawn_helper(m.twice)  # started before the signature is known
same_spare = spawn_helper(m.twice) is spare
helper = compile_ahead(m.twice, (numba.float64,))
took_spare = helper is spare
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
                  "off": off is None, "same_spare": same_spare, "took_spare": took_spare}))
"""


def _run_with_helpers(tmp_path, code: str) -> dict:
    """``code`` in a fresh process with the tiny kernel's module and a fresh numba cache,
    helpers allowed; its last stdout line, a JSON document."""
    if len(getattr(os, "sched_getaffinity", lambda _: range(os.cpu_count() or 1))(0)) < 2:
        pytest.skip("one CPU: no compile helper starts")
    (tmp_path / "tiny_kernel.py").write_text(MODULE, encoding="utf-8")
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"),
           "PYTHONPATH": os.pathsep.join([str(ROOT), str(tmp_path)])}
    env.pop("TWING_SIM_COMPILE_HELPER", None)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          env=env, timeout=300, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_the_helper_compiles_what_the_process_then_loads(tmp_path):
    doc = _run_with_helpers(tmp_path, HELPER_CHILD)
    assert doc["ok"] and doc["joined"] and not doc["pending_after"]
    assert doc["same_spare"] and doc["took_spare"]  # one child, spawned, then given its job
    assert doc["value"] == 3.0
    assert doc["hits"] == 1 and doc["misses"] == 0  # loaded, not compiled, in the parent
    assert doc["again"] and doc["off"]


SPARE_CHILD = """
import json, numba
from twing_sim.sim.cold_start import compile_pending, job_bytes, spawn_helper
import tiny_kernel as m
spare = spawn_helper(m.twice)
spare.cancel()  # no job after all: the child leaves, compiling nothing
late = spare.compile(job_bytes("twice", (numba.float64,)))  # its input is closed: refused
ok = spare.wait(120.0)
gone = spare.process.returncode
again = spawn_helper(m.twice)  # the first one is gone: a new child
replaced = again is not spare
again.cancel()
again.wait(120.0)
print(json.dumps({"ok": ok, "code": gone, "pending": compile_pending(m.twice),
                  "replaced": replaced, "late": late}))
"""


def test_a_helper_given_no_job_leaves_without_compiling(tmp_path):
    """``spawn_helper`` starts the child before the signature is known; a child whose job
    never comes (``cancel``, or the parent's end) exits 0 and compiles nothing."""
    doc = _run_with_helpers(tmp_path, SPARE_CHILD)
    assert doc["ok"] and doc["code"] == 0
    assert doc["pending"]  # nothing in the cache: the child compiled nothing
    assert doc["late"] is False
    assert doc["replaced"]


class _FakeChild:
    """A stand-in for a helper's child: running until told otherwise; records its job."""

    def __init__(self):
        self.returncode, self.jobs, self.cancelled = None, [], False

    def poll(self):
        return self.returncode


class _FakeHelper:
    def __init__(self):
        self.process = _FakeChild()

    def compile(self, job):
        self.process.jobs.append(pickle.loads(job))  # (name, signature)
        return True

    def cancel(self):
        self.process.cancelled = True


@pytest.fixture
def fake_helpers(monkeypatch):
    """``cold_start`` with empty registries, helpers allowed and children faked: the list
    of modules it started a child for."""
    from twing_sim.sim import cold_start

    spawned = []

    def spawn(module):
        spawned.append(module)
        return _FakeHelper()

    monkeypatch.setattr(cold_start, "_STARTED", {})
    monkeypatch.setattr(cold_start, "_SPARE", {})
    monkeypatch.setattr(cold_start, "_helpers_allowed", lambda: True)
    monkeypatch.setattr(cold_start, "compile_pending", lambda dispatcher: True)
    monkeypatch.setattr(cold_start, "_spawn", spawn)
    return cold_start, spawned


def _kernel():
    import numba

    from twing_sim.sim.kernel import _run_steps

    return _run_steps, (numba.float64,)


def test_the_spawned_child_gets_the_job(fake_helpers):
    cold_start, spawned = fake_helpers
    kernel, signature = _kernel()
    spare = cold_start.spawn_helper(kernel)
    assert cold_start.spawn_helper(kernel) is spare  # one spare per module
    helper = cold_start.compile_ahead(kernel, signature)
    assert helper is spare and spawned == ["twing_sim.sim.kernel"]
    assert helper.process.jobs == [("_run_steps", signature)]
    assert cold_start.compile_ahead(kernel, signature) is helper  # joined, no second job
    assert helper.process.jobs == [("_run_steps", signature)]


def test_no_spare_is_started_while_a_helper_of_the_module_compiles(fake_helpers):
    """A simulator built while the first one's helper compiles would most likely join that
    helper: a spare child would only take CPU from it."""
    cold_start, spawned = fake_helpers
    kernel, signature = _kernel()
    running = cold_start.compile_ahead(kernel, signature)
    assert spawned == ["twing_sim.sim.kernel"]
    assert cold_start.spawn_helper(kernel) is None and len(spawned) == 1
    running.process.returncode = 0  # done: the next simulator may pre-start one again
    assert cold_start.spawn_helper(kernel) is not None and len(spawned) == 2


def test_a_spare_is_cancelled_when_nothing_is_left_to_compile(fake_helpers, monkeypatch):
    cold_start, _ = fake_helpers
    kernel, signature = _kernel()
    spare = cold_start.spawn_helper(kernel)
    monkeypatch.setattr(cold_start, "compile_pending", lambda dispatcher: False)
    assert cold_start.compile_ahead(kernel, signature) is None
    assert spare.process.cancelled and cold_start._SPARE == {}
