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

Optionally (``schedule_dynamic_pressure``) the elevator deviation from trim is scaled by
``qbar_trim / qbar`` (at most 2, qbar floored at half its trim value), since elevator
effectiveness scales with dynamic pressure; this makes the law mildly nonlinear.

Parameter vector layout: see the ``P_*`` constants.
"""

from __future__ import annotations

import numpy as np

from fahvctl.model import layout, physics
from fahvctl.model.signals import X_GAMMA, X_H, X_V
from fahvctl.sim.controllers import Controller, controller_function
from fahvctl.sim.signals import (
    N_COMMANDS,
    OUT_DELTA_E_CMD,
    OUT_PHI_C_CMD,
    R_H_D,
    R_H_D_DOT,
    R_V_D,
)

__all__ = [
    "N_PARAMETERS",
    "STATE_NAMES",
    "DIAGNOSTIC_NAMES",
    "GAIN_STATE_NAMES",
    "pack",
    "update",
]

_NX = physics.N_STATES
P_XTRIM = 0  # 13 trim states
P_UTRIM = _NX  # 2 trim inputs
P_K = _NX + 2  # 2 x 15 gain, row-major
P_KI_INV = P_K + 2 * (_NX + 2)  # 2 x 2 inverse of the integrator block, row-major
P_INV_TT = P_KI_INV + 4  # 1 / T_t [1/s]; 0: no anti-windup
P_UMIN = P_INV_TT + 1  # 2 lower input limits
P_UMAX = P_UMIN + 2  # 2 upper input limits
P_SCHEDULE = P_UMAX + 2  # 1: scale the elevator deviation by qbar_trim / qbar; 0: off
P_QBAR_TRIM = P_SCHEDULE + 1  # dynamic pressure at trim [lbf/ft^2]
P_RHO0 = P_SCHEDULE + 2  # atmosphere: density at h0 [slug/ft^3]
P_H0 = P_SCHEDULE + 3  # atmosphere: reference altitude [ft]
P_HS = P_SCHEDULE + 4  # atmosphere: scale height [ft]
N_PARAMETERS = P_SCHEDULE + 5

STATE_NAMES = ("int_e_V", "int_e_h")
"""Controller states: integrals of the V [ft] and h [ft s] tracking errors."""

DIAGNOSTIC_NAMES = ("e_V", "e_h", "Phi_c_unsat", "delta_e_unsat", "qbar_ctrl", "gain_scale")
"""Diagnostics: tracking errors [ft/s, ft], the commands before the actuator's saturation
[-, rad], the dynamic pressure the schedule sees [lbf/ft^2] and its elevator gain scale [-]
(1 without the schedule)."""

OUT_E_V, OUT_E_H, OUT_PHI_UNSAT, OUT_DELTA_E_UNSAT, OUT_QBAR, OUT_GAIN_SCALE = range(
    N_COMMANDS, N_COMMANDS + 6
)
"""Output indices of :data:`DIAGNOSTIC_NAMES`, after the two commands."""

Z_INT_E_V, Z_INT_E_H = 0, 1
"""Indices of :data:`STATE_NAMES`."""

GAIN_STATE_NAMES = tuple(physics.STATE_NAMES) + STATE_NAMES
"""Column order of the 2 x 15 gain."""


def _update_py(t, z, y, r, p, dz, out):
    vd = r[R_V_D]
    if vd < 1.0:
        vd = 1.0  # python-control evaluates outputs at zero input: keep them finite
    e_v = y[X_V] - r[R_V_D]
    e_h = y[X_H] - r[R_H_D]
    e_gamma = y[X_GAMMA] - (p[P_XTRIM + X_GAMMA] + r[R_H_D_DOT] / vd)
    for j in range(N_COMMANDS):
        row = P_K + j * (_NX + 2)
        acc = p[row + X_V] * e_v + p[row + X_GAMMA] * e_gamma + p[row + X_H] * e_h
        for i in range(X_H + 1, _NX):
            acc += p[row + i] * (y[i] - p[P_XTRIM + i])
        acc += p[row + _NX + Z_INT_E_V] * z[Z_INT_E_V] + p[row + _NX + Z_INT_E_H] * z[Z_INT_E_H]
        out[j] = p[P_UTRIM + j] - acc
    # optional schedule: elevator effectiveness scales with the dynamic pressure
    rho = p[P_RHO0] * np.exp(-(y[X_H] - p[P_H0]) / p[P_HS])
    qbar = 0.5 * rho * y[X_V] * y[X_V]
    scale = 1.0
    if p[P_SCHEDULE] != 0.0:
        scale = min(p[P_QBAR_TRIM] / max(qbar, 0.5 * p[P_QBAR_TRIM]), 2.0)
        de_trim = p[P_UTRIM + OUT_DELTA_E_CMD]
        out[OUT_DELTA_E_CMD] = de_trim + scale * (out[OUT_DELTA_E_CMD] - de_trim)
    u0 = out[OUT_PHI_C_CMD]
    u1 = out[OUT_DELTA_E_CMD]
    # back-calculation anti-windup on the integrators
    excess0 = u0 - min(max(u0, p[P_UMIN]), p[P_UMAX])
    excess1 = u1 - min(max(u1, p[P_UMIN + 1]), p[P_UMAX + 1])
    g = p[P_INV_TT]
    dz[Z_INT_E_V] = e_v + g * (p[P_KI_INV] * excess0 + p[P_KI_INV + 1] * excess1)
    dz[Z_INT_E_H] = e_h + g * (p[P_KI_INV + 2] * excess0 + p[P_KI_INV + 3] * excess1)
    out[OUT_E_V] = e_v
    out[OUT_E_H] = e_h
    out[OUT_PHI_UNSAT] = u0
    out[OUT_DELTA_E_UNSAT] = u1
    out[OUT_QBAR] = qbar
    out[OUT_GAIN_SCALE] = scale


update = controller_function(_update_py)


def pack(
    trim_point, gain, *, input_limits, tracking_time: float, schedule_dynamic_pressure=False
) -> np.ndarray:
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
    schedule_dynamic_pressure : bool, optional
        Scale the elevator deviation from trim by ``qbar_trim / qbar`` (clipped to at most 2,
        with qbar floored at half its trim value): elevator effectiveness grows with qbar.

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
    pv = trim_point.params.vector
    p[P_SCHEDULE] = 1.0 if schedule_dynamic_pressure else 0.0
    p[P_QBAR_TRIM] = float(physics.outputs(trim_point.states, trim_point.inputs, pv)[6])
    p[P_RHO0] = pv[layout.RHO0]
    p[P_H0] = pv[layout.H0]
    p[P_HS] = pv[layout.SCALE_HEIGHT]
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
    schedule_dynamic_pressure: bool = False,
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
    schedule_dynamic_pressure : bool, optional
        Schedule the elevator gain on dynamic pressure (see :func:`pack`).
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
        "schedule_dynamic_pressure": bool(schedule_dynamic_pressure),
        **(extra or {}),
    }
    return Controller(
        name=name,
        update=update,
        params=pack(
            trim_point,
            gain,
            input_limits=limits,
            tracking_time=tracking_time,
            schedule_dynamic_pressure=schedule_dynamic_pressure,
        ),
        z0=np.zeros(2),
        state_names=STATE_NAMES,
        diagnostic_names=DIAGNOSTIC_NAMES,
        provenance=provenance,
    )
