"""Embedded aerodynamic solver of twing-sim (a library: imports nothing else of the project).

Modules, in the order of the paper: ``geometry`` (input types), ``airfoil`` (section data),
``propeller`` / ``bem_kernel`` / ``vortex_ring`` (full-azimuth blade-element solution, Sec. II),
``slipstream`` (Eqs. 1-5, 8), ``mesh`` / ``panel`` (the vortex-ring panel method, Sec. III),
``viscous`` (Eq. 6), ``cases`` (fundamental and auxiliary load cases of a flight condition),
``propeller_cache`` (propeller solutions shared through the rotor's axisymmetry and mirror),
``vec`` (vector helpers),
``plotting`` (the paper's figures).
"""

SOLVER_VERSION = "0.4.4"
