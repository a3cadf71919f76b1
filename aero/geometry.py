"""The solver's own input types: lifting surfaces, control surfaces, body, propellers, engines.

Everything here is a frozen dataclass in SI units (m, rad, W, rev/min where named ``rpm``).
Positions are in body axes FRD (X forward along the thrust line, Y starboard, Z down) with
the origin at the vehicle reference point; the CG is carried by the vehicle, not here.
This module imports nothing else of the project (the bottom layer: docs/architecture.md).
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass

import numpy as np


class Rotation(enum.Enum):
    """Sense of a propeller's rotation about its own thrust axis.

    ``RIGHT``: right-handed about the thrust axis (angular velocity along +thrust axis);
    seen from the front (looking aft) it turns counter-clockwise. ``LEFT``: the mirror.
    """

    RIGHT = "right"
    LEFT = "left"

    @property
    def sign(self) -> float:
        """+1 for right-handed, -1 for left-handed rotation about the thrust axis."""
        return 1.0 if self is Rotation.RIGHT else -1.0


class SurfaceKind(enum.Enum):
    """Role of a lifting surface in the vehicle."""

    WING = "wing"
    CANARD = "canard"
    FIN = "fin"
    BODY = "body"


def _frozen_array(values) -> np.ndarray:
    arr = np.array(values, dtype=float)
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class ControlSurface:
    """A trailing-edge control surface (elevon, rudder, flap) on a lifting surface.

    Attributes:
        name: unique name, used in ``Commands.surfaces_rad`` order and database keys.
        chord_fraction: c_f / c, hinge at (1 - c_f/c) of the local chord.
        span_start: start of the control surface as a fraction of the surface semispan
            (0 = root, 1 = tip) on the side given by ``side``.
        span_end: end fraction of the semispan.
        side: +1 on the starboard copy of a mirrored surface (fin pairs included), -1 on the
            port copy, 0 for a surface that is not mirrored.
        max_deflection_rad: position limit |delta| (also the largest tabulated deflection).
    """

    name: str
    chord_fraction: float
    span_start: float
    span_end: float
    side: int
    max_deflection_rad: float


@dataclass(frozen=True)
class LiftingSurface:
    """A thin lifting surface: trapezoidal planform, straight leading edge.

    The surface is described by its root leading-edge point and its span direction. For a
    horizontal surface (``vertical=False``) the span runs along +Y (and, when ``mirrored``,
    a copy along -Y); for a vertical one along ``span_sign`` * Z (FRD Z is down, so a fin
    above the body has ``span_sign = -1``).

    Attributes:
        name: unique name.
        kind: wing, canard, fin or body panel.
        root_le_m: (x, y, z) of the root leading edge in body FRD, m.
        semispan_m: span of one side (root to tip), m. Full span = 2 * semispan if mirrored.
        root_chord_m, tip_chord_m: chords, m.
        sweep_le_rad: leading-edge sweep (positive = tip aft), rad.
        dihedral_rad: dihedral (horizontal surfaces) or cant (vertical), rad.
        incidence_rad: incidence of the chord line to body X, rad.
        section: shipped section name (``aero.airfoil``), e.g. ``"naca0015"``.
        mirrored: True for a surface mirrored about the body X-Z plane.
        vertical: True for a fin (span in the X-Z plane).
        span_sign: for vertical surfaces, +1 spans toward +Z (down), -1 toward -Z (up).
        control_surfaces: trailing-edge controls on this surface.
    """

    name: str
    kind: SurfaceKind
    root_le_m: tuple[float, float, float]
    semispan_m: float
    root_chord_m: float
    tip_chord_m: float
    section: str
    sweep_le_rad: float = 0.0
    dihedral_rad: float = 0.0
    incidence_rad: float = 0.0
    mirrored: bool = True
    vertical: bool = False
    span_sign: int = 1
    control_surfaces: tuple[ControlSurface, ...] = ()

    @property
    def span_m(self) -> float:
        """Total span, m (tip to tip for a mirrored surface)."""
        return self.semispan_m * (2.0 if self.mirrored else 1.0)

    @property
    def area_m2(self) -> float:
        """Planform area of the whole surface, m^2."""
        return 0.5 * (self.root_chord_m + self.tip_chord_m) * self.span_m


@dataclass(frozen=True)
class Body:
    """Fuselage, modelled in the panel method as a cruciform of two thin plates.

    Attributes:
        length_m: overall length, m.
        width_m: maximum width (diamond / round fuselage diameter), m.
        nose_x_m: X of the nose in body FRD, m.
        cruciform_width_m: width (and height) of the cruciform plates, m. The demonstrator's
            diamond fuselage uses its full width; a round fuselage uses half its diameter.
        frontal_area_m2: area for the parasite-drag estimate, m^2.
        cd_frontal: frontal-area drag coefficient (Hoerner), dimensionless.
    """

    length_m: float
    width_m: float
    nose_x_m: float
    cruciform_width_m: float
    frontal_area_m2: float
    cd_frontal: float


@dataclass(frozen=True, eq=False)
class BladeTable:
    """Blade planform and twist along the radius.

    Attributes:
        r_R: radial stations r/R, strictly increasing, in (0, 1].
        c_R: chord over tip radius c/R at each station (> 0).
        beta_rad: blade angle to the plane of rotation at each station, rad.
    """

    r_R: np.ndarray
    c_R: np.ndarray
    beta_rad: np.ndarray

    def __post_init__(self) -> None:
        object.__setattr__(self, "r_R", _frozen_array(self.r_R))
        object.__setattr__(self, "c_R", _frozen_array(self.c_R))
        object.__setattr__(self, "beta_rad", _frozen_array(self.beta_rad))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, BladeTable):
            return NotImplemented
        return all(
            np.array_equal(getattr(self, k), getattr(other, k)) for k in ("r_R", "c_R", "beta_rad")
        )

    def __hash__(self) -> int:
        return hash((self.r_R.tobytes(), self.c_R.tobytes(), self.beta_rad.tobytes()))


@dataclass(frozen=True, eq=False)
class EngineCurve:
    """Power available from an engine as a function of shaft speed and throttle.

    P_avail(n, tau) = P_idle(n) + tau * (P_full(n) - P_idle(n)),  0 <= tau <= 1,

    linear interpolation in rpm between the tabulated points, held constant beyond them.
    ``tau = 0`` is idle: P_idle is positive below the idle speed and negative (friction and
    pumping loss) above it, so a windmilling propeller at idle finds a finite rpm.

    Attributes:
        name: engine name.
        rpm: tabulated shaft speeds, rev/min, strictly increasing.
        power_full_W: wide-open-throttle shaft power at each rpm, W.
        power_idle_W: shaft power at throttle 0 at each rpm, W.
        max_power_W: rated maximum power, W (the documented nameplate figure).
    """

    name: str
    rpm: np.ndarray
    power_full_W: np.ndarray
    power_idle_W: np.ndarray
    max_power_W: float

    def __post_init__(self) -> None:
        for key in ("rpm", "power_full_W", "power_idle_W"):
            object.__setattr__(self, key, _frozen_array(getattr(self, key)))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, EngineCurve):
            return NotImplemented
        return (
            self.name == other.name
            and self.max_power_W == other.max_power_W
            and all(
                np.array_equal(getattr(self, k), getattr(other, k))
                for k in ("rpm", "power_full_W", "power_idle_W")
            )
        )

    def __hash__(self) -> int:
        return hash((self.name, self.rpm.tobytes(), self.power_full_W.tobytes()))

    def power_available_W(self, rpm, throttle) -> np.ndarray:
        """P_avail(n, tau) in W; broadcasts ``rpm`` (rev/min) against ``throttle`` (0..1)."""
        rpm = np.asarray(rpm, dtype=float)
        tau = np.clip(np.asarray(throttle, dtype=float), 0.0, 1.0)
        full = np.interp(rpm, self.rpm, self.power_full_W)
        idle = np.interp(rpm, self.rpm, self.power_idle_W)
        return idle + tau * (full - idle)


@dataclass(frozen=True)
class Propeller:
    """A fixed-pitch propeller and where it sits.

    Attributes:
        name: unique name.
        diameter_m: tip diameter D = 2R, m.
        blades: blade count B.
        hub_radius_m: hub (nacelle) radius, m; blade elements start here.
        rotation: sense of rotation about the thrust axis.
        section: blade section name (a cambered section table in ``aero.airfoil``).
        blade: blade planform and twist.
        position_m: disc centre in body FRD, m.
        axis: unit thrust direction in body FRD (default +X).
        engine: the engine's power-available curve (None for a stand-alone propeller).
    """

    name: str
    diameter_m: float
    blades: int
    hub_radius_m: float
    rotation: Rotation
    section: str
    blade: BladeTable
    position_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    axis: tuple[float, float, float] = (1.0, 0.0, 0.0)
    engine: EngineCurve | None = None

    @property
    def radius_m(self) -> float:
        """Tip radius R, m."""
        return 0.5 * self.diameter_m

    @property
    def disc_area_m2(self) -> float:
        """Disc area pi R^2, m^2."""
        return float(np.pi * self.radius_m**2)


@dataclass(frozen=True)
class AeroGeometry:
    """Everything the solver needs about a vehicle's outer shape and propulsion.

    Attributes:
        surfaces: lifting surfaces (wing, canard, fins), any number, zero included.
        body: the fuselage, or None.
        propellers: propellers, any number, zero included.
        cg_m: centre of gravity in body FRD, m (moment reference for loads).
        reference_area_m2, reference_chord_m, reference_span_m: coefficient references.
    """

    surfaces: tuple[LiftingSurface, ...] = ()
    body: Body | None = None
    propellers: tuple[Propeller, ...] = ()
    cg_m: tuple[float, float, float] = (0.0, 0.0, 0.0)
    reference_area_m2: float = 1.0
    reference_chord_m: float = 1.0
    reference_span_m: float = 1.0


def wing_midchord_distance(geometry: AeroGeometry, prop: Propeller) -> float | None:
    """Eq. 1's distance s from the disc to the wing mid-chord, m: along the thrust axis
    (positive behind the disc), to the mid-chord of the first WING surface at the disc
    centre's spanwise station (taper and sweep included); None without a wing. For the
    demonstrator s = 0.320 + 0.336/2 = 0.488 m (1.6 ft, the paper's Sec. II B)."""
    wing = next((s for s in geometry.surfaces if s.kind is SurfaceKind.WING), None)
    if wing is None:
        return None
    root = np.asarray(wing.root_le_m, float)
    centre = np.asarray(prop.position_m, float)
    eta = 0.0
    if not wing.vertical and wing.semispan_m > 0.0:
        eta = float(np.clip(abs(centre[1] - root[1]) / wing.semispan_m, 0.0, 1.0))
    x_le = root[0] - eta * wing.semispan_m * math.tan(wing.sweep_le_rad)
    chord = wing.root_chord_m + eta * (wing.tip_chord_m - wing.root_chord_m)
    mid = np.array([x_le - 0.5 * chord, centre[1], root[2]])
    axis = np.asarray(prop.axis, float)
    return float(np.dot(centre - mid, axis / np.linalg.norm(axis)))


#: Names of the section tables shipped in ``aero/data`` (``aero.airfoil.load_section``).
#: Symmetric wing/fin sections from Sheldahl & Klimas; cambered blade sections from NeuralFoil.
KNOWN_SECTIONS: tuple[str, ...] = ("naca0012", "naca0015", "clarky", "naca4412", "naca4406")


def frd_to_aero_axes(vectors) -> np.ndarray:
    """Body FRD (x fwd, y stbd, z down) -> the paper's aero axes (x aft, y stbd, z up).

    A rotation of 180 deg about Y (determinant +1), so it applies to positions, velocities,
    forces and moments alike; it is its own inverse. ``vectors`` has a last axis of size 3.
    """
    v = np.asarray(vectors, dtype=float)
    return v * np.array([-1.0, 1.0, -1.0])


aero_to_frd_axes = frd_to_aero_axes
