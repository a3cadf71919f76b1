"""Session fixtures shared by the test tree (one definition instead of a copy per module).

- ``database``: path of the suite's aero database (``twing`` vehicle, coarse grid, ``test``
  envelope; :func:`twing_sim.database.cache.test_database`: built once into the user cache,
  then reused between runs).
- ``twing``: the shipped ``twing`` vehicle (``load_vehicle("twing")``, a frozen dataclass:
  safe to share).
"""

from __future__ import annotations

from pathlib import Path

import pytest


@pytest.fixture(scope="session")
def database() -> Path:
    from twing_sim.database import cache as aero_cache

    return aero_cache.test_database()


@pytest.fixture(scope="session")
def twing():
    from twing_sim.vehicle.model import load_vehicle

    return load_vehicle("twing")
