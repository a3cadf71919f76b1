"""rerun replay of flights: the only part of twing-sim that imports rerun.

Modules: ``recording`` (flight log -> ``.rrd``, live recording, reading ``.rrd`` back),
``model`` (what the viewer draws: geometry, slipstream, loads). The recording's names load on
first access, so ``import twing_sim.replay.model`` leaves rerun unloaded.
"""

from typing import Any

_LAZY = ("LiveRecorder", "log_to_rrd", "read_rrd", "vehicle_log")


def __getattr__(name: str) -> Any:  # PEP 562 lazy exports
    if name in _LAZY:
        from twing_sim.replay import recording

        return getattr(recording, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
