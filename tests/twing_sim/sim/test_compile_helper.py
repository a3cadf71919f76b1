"""The Simulator's use of the compile helper (twing_sim/sim/cold_start.py ``compile_ahead``,
tested in test_compile_notice.py): it predicts the signature its step kernel is then called
with."""

from __future__ import annotations

import pytest

import twing_sim.sim.simulator as simulator_module
from twing_sim.sim.kernel import _run_steps, kernel_args_type, make_kernel_args
from twing_sim.sim.simulator import Simulator


@pytest.mark.parametrize("batch, parallel", [(None, None), (3, False), (3, True)])
def test_the_predicted_signature_is_the_one_the_step_is_compiled_for(database, monkeypatch,
                                                                     batch, parallel):
    """What ``Simulator`` hands the helper is a signature the first step then uses: a wrong
    prediction would compile the kernel twice (in the helper, then again here)."""
    asked, order = [], []
    monkeypatch.setattr(simulator_module, "compile_pending", lambda kernel: True)
    monkeypatch.setattr(simulator_module, "compile_notice", lambda kernel: True)
    monkeypatch.setattr(simulator_module, "spawn_helper", lambda kernel: order.append(kernel))

    def compile_ahead(kernel, signature):  # as if this process were to compile it itself
        asked.append((kernel, signature))
        order.append(signature)

    monkeypatch.setattr(simulator_module, "compile_ahead", compile_ahead)
    sim = Simulator.from_vehicle("twing", batch=batch, database=database, parallel=parallel,
                                 seed=1)
    sim.run(2)
    (kernel, signature), = asked
    assert kernel is _run_steps  # also for the parallel run: its groups take the same types
    assert signature in kernel.overloads
    # the child was started at the construction, before the signature was worked out
    assert order == [_run_steps, signature]


def test_a_simulator_that_will_not_step_starts_no_helper(database, monkeypatch):
    spawned = []
    monkeypatch.setattr(simulator_module, "compile_notice", lambda kernel: True)
    monkeypatch.setattr(simulator_module, "spawn_helper", spawned.append)
    monkeypatch.setattr(simulator_module, "compile_pending", lambda kernel: False)
    Simulator.from_vehicle("twing", database=database, compile_helper=False)
    assert spawned == []


def test_kernel_args_type_is_the_built_records_type(database):
    import numba

    sim = Simulator.from_vehicle("twing", batch=2, database=database, sensors=True)
    values = sim._group_args(sim._kernel_records(), 0, 2)
    assert kernel_args_type(*values) == numba.typeof(make_kernel_args(*values))
