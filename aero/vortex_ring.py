"""Empirical induced velocity in the vortex-ring and turbulent-wake states (docs/conventions.md).

Between hover and the windmill-brake state (0 > V_c > -2 v_h along the axis) momentum
theory has no valid solution. The blade-element kernel then takes the streamtube's axial
mass-flux velocity from Leishman's empirical induced-velocity curve, made continuous with
momentum theory at both ends, instead of |V_a + v|. The same treatment covers the
turbulent-wake state of a heavily loaded windmilling rotor (flow from the front, thrust
negative). Elements where it applies are flagged by the kernel.
"""

from __future__ import annotations

import numba as nb
import numpy as np

from aero.kernel_cache import JIT

#: Coefficients of the empirical induced-velocity curve in the vortex-ring state,
#: v/v_h = k0 + k1 x + k2 x^2 + k3 x^3 + k4 x^4 for -2 <= x = V_c/v_h <= 0
#: (Leishman, Principles of Helicopter Aerodynamics, 2nd ed., 2006, Sec. 2.14.4, fit to the
#: flight-test data of Castles & Gray / Washizu). Leishman's k0 = kappa = 1.15 (induced-power
#: factor) is set to 1 and k4 = -0.655 adjusted to -0.656625 so that the curve meets the
#: momentum solutions exactly at x = 0 (hover) and at x = -2 (windmill brake state).
VRS_COEFFICIENTS = (1.0, -1.125, -1.372, -1.718, -0.656625)

_N_VRS_TABLE = 4001


def _vrs_table() -> tuple[np.ndarray, np.ndarray]:
    """Tabulate g(z) = U_axial_eff / |v| on a uniform z grid over [0, 2].

    With z = -V_a / v (z in (0, 2) is the vortex-ring state in descent, and the turbulent-wake
    state of a windmilling rotor), the empirical curve y = v/v_h = f(x) gives
    v_h^2 = v^2 g(z), so the momentum relation v_h^2 = v U_eff holds with U_eff = |v| g(z),
    g = 1/f(x)^2 where x solves z = -x / f(x). g(0) = 1 = |1 - z| and g(2) = 1 = |1 - z| make
    it continuous with U = |V_a + v| outside the region.
    """
    k0, k1, k2, k3, k4 = VRS_COEFFICIENTS
    x = np.linspace(-2.0, 0.0, 200001)
    f = k0 + k1 * x + k2 * x**2 + k3 * x**3 + k4 * x**4
    z = -x / f  # strictly decreasing in x over [-2, 0] (checked in tests)
    zt = np.linspace(0.0, 2.0, _N_VRS_TABLE)
    ft = np.interp(zt, z[::-1], f[::-1])
    return zt, 1.0 / ft**2


VRS_Z, VRS_G = _vrs_table()


@nb.njit(**JIT, inline="always")
def axial_flux_velocity(v, va, g_tab):
    """U_axial for the momentum balance: |V_a + v|, or |v| g(z) in the vortex-ring state."""
    if v != 0.0:
        z = -va / v
        if 0.0 < z < 2.0:
            s = z * (g_tab.shape[0] - 1) / 2.0
            i = int(s)
            if i >= g_tab.shape[0] - 1:
                i = g_tab.shape[0] - 2
            w = s - i
            return abs(v) * ((1.0 - w) * g_tab[i] + w * g_tab[i + 1]), True
    return abs(va + v), False
