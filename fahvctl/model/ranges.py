"""Units and physical ranges of every parameter-set key, checked when a file is loaded.

:data:`UNITS` is the one statement of each coefficient's units (the literature's: ft, slug,
lbf, s, rad); a file must write exactly these (whitespace aside), so a value in other units
cannot slip in. :data:`RANGES` bounds the keys that have a physical range (positive masses and
frequencies, non-negative damping, angle limits inside a quarter turn...). Aerodynamic
curve-fit coefficients have no range of their own: :mod:`fahvctl.model.sanity` evaluates the
physics with them instead.
"""

from __future__ import annotations

import math
from types import MappingProxyType

__all__ = ["UNITS", "RANGES", "Range"]

UNITS = MappingProxyType(
    {
        # [rigid]
        "mass": "slug/ft",
        "inertia_yy": "slug ft^2/ft",
        "reference_area": "ft^2/ft",
        "mean_chord": "ft",
        "thrust_moment_arm": "ft",
        "rho0": "slug/ft^3",
        "h0": "ft",
        "scale_height": "ft",
        "gravity": "ft/s^2",
        "CL_a": "1/rad",
        "CL_de": "1/rad",
        "CL_0": "1",
        "CD_a2": "1/rad^2",
        "CD_a": "1/rad",
        "CD_de2": "1/rad^2",
        "CD_de": "1/rad",
        "CD_0": "1",
        "CM_a2": "1/rad^2",
        "CM_a": "1/rad",
        "CM_0": "1",
        "c_e": "1/rad",
        "b1": "lbf/ft/rad^3",
        "b2": "lbf/ft/rad^3",
        "b3": "lbf/ft/rad^2",
        "b4": "lbf/ft/rad^2",
        "b5": "lbf/ft/rad",
        "b6": "lbf/ft/rad",
        "b7": "lbf/ft",
        "b8": "lbf/ft",
        # [engine]
        "zeta_n": "1",
        "omega_n": "rad/s",
        # [structure]
        "zeta_m": "1",
        "omega_1": "rad/s",
        "omega_2": "rad/s",
        "omega_3": "rad/s",
        # [canard]
        "CL_dc": "1/rad",
        "CD_dc2": "1/rad^2",
        "CD_dc": "1/rad",
        "CM_dc": "1/rad",
        "k_ec": "1",
        # [coupling]
        "CT_eta1": "lbf/ft per unit eta",
        "CT_eta2": "lbf/ft per unit eta",
        "CT_eta3": "lbf/ft per unit eta",
        "CL_eta1": "1 per unit eta",
        "CL_eta2": "1 per unit eta",
        "CL_eta3": "1 per unit eta",
        "CD_eta1": "1 per unit eta",
        "CD_eta2": "1 per unit eta",
        "CD_eta3": "1 per unit eta",
        "CM_eta1": "1 per unit eta",
        "CM_eta2": "1 per unit eta",
        "CM_eta3": "1 per unit eta",
        "N1_a2": "1/s^2 per rad^2",
        "N1_a": "1/s^2 per rad",
        "N1_de": "1/s^2 per rad",
        "N1_dc": "1/s^2 per rad",
        "N1_0": "1/s^2",
        "N1_eta1": "1/s^2 per unit eta",
        "N1_eta2": "1/s^2 per unit eta",
        "N1_eta3": "1/s^2 per unit eta",
        "N2_a2": "1/s^2 per rad^2",
        "N2_a": "1/s^2 per rad",
        "N2_de": "1/s^2 per rad",
        "N2_dc": "1/s^2 per rad",
        "N2_0": "1/s^2",
        "N2_eta1": "1/s^2 per unit eta",
        "N2_eta2": "1/s^2 per unit eta",
        "N2_eta3": "1/s^2 per unit eta",
        "N3_a2": "1/s^2 per rad^2",
        "N3_a": "1/s^2 per rad",
        "N3_de": "1/s^2 per rad",
        "N3_dc": "1/s^2 per rad",
        "N3_0": "1/s^2",
        "N3_eta1": "1/s^2 per unit eta",
        "N3_eta2": "1/s^2 per unit eta",
        "N3_eta3": "1/s^2 per unit eta",
        # [limits]
        "Phi_min": "1",
        "Phi_max": "1",
        "delta_e_min": "rad",
        "delta_e_max": "rad",
        "alpha_min": "rad",
        "alpha_max": "rad",
        "V_min": "ft/s",
        "V_max": "ft/s",
        "h_min": "ft",
        "h_max": "ft",
    }
)
"""Units of every coefficient and limit, as parameter files write them."""


class Range(tuple):
    """``(low, high, low_open, high_open)``; ``None`` for an unbounded side."""

    __slots__ = ()

    def __new__(cls, low=None, high=None, *, low_open=False, high_open=False):
        return super().__new__(cls, (low, high, low_open, high_open))

    def as_kwargs(self) -> dict:
        """Keyword arguments of :func:`fahvctl.tomlfiles.check_range`."""
        low, high, low_open, high_open = self
        return {"low": low, "high": high, "low_open": low_open, "high_open": high_open}


_POSITIVE = Range(0.0, None, low_open=True)
_QUARTER_TURN = Range(-math.pi / 2, math.pi / 2)

RANGES = MappingProxyType(
    {
        "mass": _POSITIVE,
        "inertia_yy": _POSITIVE,
        "reference_area": _POSITIVE,
        "mean_chord": _POSITIVE,
        "rho0": _POSITIVE,
        "scale_height": _POSITIVE,
        "gravity": _POSITIVE,
        "zeta_n": Range(0.0, 10.0, low_open=True),
        "omega_n": _POSITIVE,
        "zeta_m": Range(0.0, 10.0),
        "omega_1": _POSITIVE,
        "omega_2": _POSITIVE,
        "omega_3": _POSITIVE,
        "Phi_min": Range(0.0, 10.0),
        "Phi_max": Range(0.0, 10.0),
        "delta_e_min": _QUARTER_TURN,
        "delta_e_max": _QUARTER_TURN,
        "alpha_min": _QUARTER_TURN,
        "alpha_max": _QUARTER_TURN,
        "V_min": Range(0.0, 30000.0, low_open=True),
        "V_max": Range(0.0, 30000.0, low_open=True),
        "h_min": Range(0.0, 300000.0),
        "h_max": Range(0.0, 300000.0),
    }
)
"""Physical range of the keys that have one (closed unless marked open)."""
