"""Tests of aero/geometry.py: Eq. 1's disc-to-wing distance (``wing_midchord_distance``).

Reference numbers: the demonstrator's 1.6 ft from the disc to the wing mid-chord (DESIGN.md;
paper Sec. IIB: the wing lies 0.320 m behind the propeller face, chord 0.336 m); the swept,
tapered and tilted cases by hand from the planform.
"""

import dataclasses
import math

import pytest

from aero.cases import wing_distance
from aero.geometry import (
    AeroGeometry,
    LiftingSurface,
    SurfaceKind,
    wing_midchord_distance,
)
from twing_sim.vehicle.model import load_vehicle

FT = 0.3048  # m per ft (exact)


def _wing(**kw) -> LiftingSurface:
    base = {"name": "wing", "kind": SurfaceKind.WING, "root_le_m": (0.0, 0.0, 0.0),
            "semispan_m": 1.0, "root_chord_m": 0.4, "tip_chord_m": 0.2, "section": "naca0015"}
    return LiftingSurface(**(base | kw))


def test_demonstrator_distance_is_1_6_ft():
    v = load_vehicle("twing")
    for prop in v.aero.propellers:
        assert wing_midchord_distance(v.aero, prop) == pytest.approx(1.6 * FT, abs=1e-3)
        assert wing_distance(v.aero, prop) == wing_midchord_distance(v.aero, prop)


def test_swept_tapered_wing_at_the_disc_station():
    prop = load_vehicle("twing").aero.propellers[1]
    prop = dataclasses.replace(prop, position_m=(0.3, 0.5, 0.0))
    sweep = math.radians(30.0)
    geo = AeroGeometry(surfaces=(_wing(sweep_le_rad=sweep),), propellers=(prop,))
    # half-way out: leading edge 0.5 tan(30 deg) aft of the root's, local chord 0.3 m
    want = 0.3 + 0.5 * math.tan(sweep) + 0.5 * 0.3
    assert wing_midchord_distance(geo, prop) == pytest.approx(want, rel=1e-12)


def test_tilted_thrust_axis_projects_the_offset():
    prop = load_vehicle("twing").aero.propellers[1]
    t = math.radians(10.0)
    prop = dataclasses.replace(prop, position_m=(0.3, 0.0, 0.1), axis=(math.cos(t), 0.0,
                                                                        math.sin(t)))
    geo = AeroGeometry(surfaces=(_wing(tip_chord_m=0.4),), propellers=(prop,))
    want = (0.3 + 0.2) * math.cos(t) + 0.1 * math.sin(t)  # (centre - mid-chord) . axis
    assert wing_midchord_distance(geo, prop) == pytest.approx(want, rel=1e-12)


def test_no_wing_or_a_wing_ahead():
    prop = load_vehicle("twing").aero.propellers[1]
    assert wing_midchord_distance(AeroGeometry(propellers=(prop,)), prop) is None
    assert wing_distance(AeroGeometry(propellers=(prop,)), prop) == 0.0
    ahead = dataclasses.replace(prop, position_m=(-1.0, 0.0, 0.0))
    geo = AeroGeometry(surfaces=(_wing(),), propellers=(ahead,))
    assert wing_midchord_distance(geo, ahead) < 0.0
    assert wing_distance(geo, ahead) == 0.0  # no contraction ahead of the wing
