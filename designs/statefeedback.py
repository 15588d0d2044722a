"""Linear state feedback with integral action and back-calculation anti-windup.

The compiled law shared by the LQR (:mod:`fahvctl.designs.lqr`) and the LMI robust design
(:mod:`fahvctl.designs.lmi`); they differ only in the gain they put in the parameter vector.
With the 13 plant states ``x``, the reference point ``x_d`` (the trim with ``V_d``, ``h_d``
and ``gamma_d = h_d' / V_d``) and the integrator state ``z = (int e_V, int e_h)`` [ft, ft s]:

    u     = u_trim - K [x - x_d ; z]                     (unsaturated command)
    u_sat = clip(u, u_min, u_max)                        (the actuator's saturation)
    z'    = (e_V, e_h) + (1 / T_t) K_I^-1 (u - u_sat)    (back-calculation anti-windup)

``K_I`` is the 2x2 integrator block of ``K``: with ``u = ... - K_I z`` the correction term
gives ``d(u)/dt = ... - (u - u_sat) / T_t``, i.e. while a channel is saturated the
integrators are bled so that the unsaturated command returns to the limit with the tracking
time constant ``T_t`` [s] (Astrom and Hagglund's back-calculation, written for the MIMO
integrator block). ``T_t = inf`` (stored as 0 in ``1/T_t``) switches anti-windup off. A gain
entry of zero leaves a state unused (the LMI design feeds back a reduced state).

Parameter vector layout: see the ``P_*`` constants.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fahvctl.model import physics
from fahvctl.sim.controllers import Controller, controller_function

__all__ = [
    "N_PARAMETERS",
    "STATE_NAMES",
    "DIAGNOSTIC_NAMES",
    "GAIN_STATE_NAMES",
    "pack",
    "deriv",
    "output",
]

_NX = physics.N_STATES
P_XTRIM = 0  # 13 trim states
P_UTRIM = _NX  # 2 trim inputs
P_K = _NX + 2  # 2 x 15 gain, row-major
P_KI_INV = P_K + 2 * (_NX + 2)  # 2 x 2 inverse of the integrator block, row-major
P_INV_TT = P_KI_INV + 4  # 1 / T_t [1/s]; 0: no anti-windup
P_UMIN = P_INV_TT + 1  # 2 lower input limits
P_UMAX = P_UMIN + 2  # 2 upper input limits
N_PARAMETERS = P_UMAX + 2

STATE_NAMES = ("int_e_V", "int_e_h")
"""Controller states: integrals of the V [ft] and h [ft s] tracking errors."""

DIAGNOSTIC_NAMES = ("e_V", "e_h", "Phi_c_unsat", "delta_e_unsat")
"""Diagnostics: tracking errors [ft/s, ft] and the unsaturated commands [-, rad]."""

GAIN_STATE_NAMES = tuple(physics.STATE_NAMES) + STATE_NAMES
"""Column order of the 2 x 15 gain."""


@njit(cache=True, error_model="numpy")
def _command(z, y, r, p, u):
    """Unsaturated command into ``u`` (2,); returns ``(e_V, e_h)``."""
    n = 13
    vd = r[0]
    if vd < 1.0:
        vd = 1.0  # python-control evaluates outputs at zero input: keep them finite
    e_v = y[0] - r[0]
    e_h = y[2] - r[4]
    e_gamma = y[1] - (p[1] + r[5] / vd)
    for j in range(2):
        row = P_K + j * (n + 2)
        acc = p[row] * e_v + p[row + 1] * e_gamma + p[row + 2] * e_h
        for i in range(3, n):
            acc += p[row + i] * (y[i] - p[P_XTRIM + i])
        acc += p[row + n] * z[0] + p[row + n + 1] * z[1]
        u[j] = p[P_UTRIM + j] - acc
    return e_v, e_h


def _deriv_py(t, z, y, r, p):
    u = np.empty(2)
    e_v, e_h = _command(z, y, r, p, u)
    excess0 = u[0] - min(max(u[0], p[P_UMIN]), p[P_UMAX])
    excess1 = u[1] - min(max(u[1], p[P_UMIN + 1]), p[P_UMAX + 1])
    g = p[P_INV_TT]
    dz = np.empty(2)
    dz[0] = e_v + g * (p[P_KI_INV] * excess0 + p[P_KI_INV + 1] * excess1)
    dz[1] = e_h + g * (p[P_KI_INV + 2] * excess0 + p[P_KI_INV + 3] * excess1)
    return dz


def _output_py(t, z, y, r, p):
    u = np.empty(2)
    e_v, e_h = _command(z, y, r, p, u)
    out = np.empty(6)
    out[0] = u[0]
    out[1] = u[1]
    out[2] = e_v
    out[3] = e_h
    out[4] = u[0]
    out[5] = u[1]
    return out


deriv = controller_function(_deriv_py)
output = controller_function(_output_py)


def pack(trim_point, gain, *, input_limits, tracking_time: float) -> np.ndarray:
    """The law's parameter vector.

    Parameters
    ----------
    trim_point : TrimPoint
        Supplies the trim states and inputs.
    gain : ndarray, shape (2, 15)
        Gain on ``[x - x_d ; z]`` in :data:`GAIN_STATE_NAMES` order (``u = u_trim - K ...``).
    input_limits : tuple
        ``((Phi_min, Phi_max), (delta_e_min, delta_e_max))`` [-, rad].
    tracking_time : float
        Anti-windup tracking time constant T_t [s]; ``inf`` turns anti-windup off.

    Returns
    -------
    ndarray
    """
    gain = np.asarray(gain, dtype=float)
    if gain.shape != (2, _NX + 2):
        raise ValueError(f"gain must be 2 x {_NX + 2}, got {gain.shape}")
    if not tracking_time > 0:
        raise ValueError("tracking_time must be positive (inf: no anti-windup)")
    ki = gain[:, _NX:]
    p = np.zeros(N_PARAMETERS)
    p[P_XTRIM : P_XTRIM + _NX] = trim_point.states
    p[P_UTRIM : P_UTRIM + 2] = trim_point.inputs
    p[P_K : P_K + gain.size] = gain.reshape(-1)
    if np.isfinite(tracking_time):
        if abs(np.linalg.det(ki)) < 1e-12 * max(1.0, np.abs(ki).max() ** 2):
            raise ValueError("the integrator gain block is singular: no back-calculation")
        p[P_KI_INV : P_KI_INV + 4] = np.linalg.inv(ki).reshape(-1)
        p[P_INV_TT] = 1.0 / tracking_time
    (lo0, hi0), (lo1, hi1) = input_limits
    p[P_UMIN : P_UMIN + 2] = (lo0, lo1)
    p[P_UMAX : P_UMAX + 2] = (hi0, hi1)
    return p


def controller(
    trim_point,
    gain,
    *,
    name: str,
    tracking_time: float,
    design: str,
    method: str,
    design_file,
    extra=None,
) -> Controller:
    """A :class:`~fahvctl.sim.controllers.Controller` running this law with ``gain``.

    Parameters
    ----------
    trim_point : TrimPoint
        Trim the gain was designed at (states, inputs and the parameter set's input limits).
    gain : ndarray, shape (2, 15)
        Gain in :data:`GAIN_STATE_NAMES` order.
    name : str
        Controller name.
    tracking_time : float
        Anti-windup tracking time constant [s]; ``inf`` turns anti-windup off.
    design, method : str
        Provenance: the design module and how the gain was computed.
    design_file : Mapping
        Provenance of the design file (path and sha256).
    extra : Mapping, optional
        More provenance entries.

    Returns
    -------
    Controller
    """
    prm = trim_point.params
    limits = ((prm["Phi_min"], prm["Phi_max"]), (prm["delta_e_min"], prm["delta_e_max"]))
    provenance = {
        "design": design,
        "method": method,
        "design_file": design_file,
        "trim": {
            "velocity": trim_point.velocity,
            "altitude": trim_point.altitude,
            "gamma": trim_point.gamma,
            "parameters": prm.provenance(),
        },
        "anti_windup_tracking_time_s": None if np.isinf(tracking_time) else tracking_time,
        "gain": np.asarray(gain).tolist(),
        "gain_state_order": list(GAIN_STATE_NAMES),
        **(extra or {}),
    }
    return Controller(
        name=name,
        deriv=deriv,
        output=output,
        params=pack(trim_point, gain, input_limits=limits, tracking_time=tracking_time),
        z0=np.zeros(2),
        state_names=STATE_NAMES,
        diagnostic_names=DIAGNOSTIC_NAMES,
        provenance=provenance,
    )
