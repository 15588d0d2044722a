"""LQR with integral action on the V and h errors: the controller contract's test design.

The gain comes from ``ct.lqr(A, B, Q, R, integral_action=C)`` on the linearization at trim
(all 13 states), with Bryson-style weights ``Q_ii = 1 / (max deviation)^2``; ``C`` selects V and
h, so the controller integrates ``e_V = V - V_d`` and ``e_h = h - h_d``. The control law is

    u = u_trim - K [x - x_d ; z],        x_d = x_trim with V_d, h_d, gamma_d = h_d' / V_d,

and, optionally, the elevator deviation is scheduled on dynamic pressure,
``delta_e - delta_e_trim <- (qbar_trim / qbar) (delta_e - delta_e_trim)`` (elevator effectiveness
scales with qbar), which makes the law mildly nonlinear.

This is deliberately simple: the comparison LQR with anti-windup is a later issue.
"""

from __future__ import annotations

import math
from types import MappingProxyType

import control as ct
import numpy as np

from fahvctl.model import layout, physics
from fahvctl.model.linearize import linearize
from fahvctl.model.trim import TrimPoint, trim
from fahvctl.sim.controllers import Controller, controller_function

__all__ = ["DEFAULT_MAX_DEVIATIONS", "DEFAULT_MAX_INPUTS", "design"]

DEFAULT_MAX_DEVIATIONS = MappingProxyType(
    {
        "V": 5.0,  # ft/s
        "gamma": 0.01,  # rad
        "h": 10.0,  # ft
        "alpha": 0.02,  # rad
        "Q": 0.05,  # rad/s
        "eta1": 1.0,
        "eta1_dot": 10.0,
        "eta2": 1.0,
        "eta2_dot": 10.0,
        "eta3": 1.0,
        "eta3_dot": 10.0,
        "Phi": 0.5,
        "Phi_dot": 5.0,
        "int_e_V": 20.0,  # ft
        "int_e_h": 50.0,  # ft s
    }
)
"""Bryson maxima for the 13 states and the two integrator states (state units)."""

DEFAULT_MAX_INPUTS = MappingProxyType({"Phi_c": 0.2, "delta_e": 0.1})
"""Bryson maxima for the inputs ([-], [rad])."""

# parameter vector layout
_NX = physics.N_STATES
_P_XTRIM = 0
_P_UTRIM = _NX
_P_K = _NX + 2
_NK = 2 * (_NX + 2)
_P_QBAR = _P_K + _NK
_P_RHO0 = _P_QBAR + 1
_P_H0 = _P_QBAR + 2
_P_HS = _P_QBAR + 3
_P_SCHEDULE = _P_QBAR + 4
_NP = _P_QBAR + 5

_IV = physics.STATE_NAMES.index("V")
_IH = physics.STATE_NAMES.index("h")
_IG = physics.STATE_NAMES.index("gamma")


def _deriv_py(t, z, y, r, p):
    dz = np.empty(2)
    dz[0] = y[0] - r[0]
    dz[1] = y[2] - r[4]
    return dz


def _output_py(t, z, y, r, p):
    n = 13
    vd = r[0]
    if vd < 1.0:
        vd = 1.0  # python-control evaluates outputs at zero input: keep them finite
    e_v = y[0] - r[0]
    e_h = y[2] - r[4]
    e_gamma = y[1] - (p[1] + r[5] / vd)
    out = np.empty(6)
    for j in range(2):
        row = n + 2 + j * (n + 2)
        acc = p[row] * e_v + p[row + 1] * e_gamma + p[row + 2] * e_h
        for i in range(3, n):
            acc += p[row + i] * (y[i] - p[i])
        acc += p[row + n] * z[0] + p[row + n + 1] * z[1]
        out[j] = p[n + j] - acc
    # dynamic pressure from the measured state, with the vehicle's exponential atmosphere
    k = n + 2 + 2 * (n + 2)
    qbar_trim = p[k]
    rho = p[k + 1] * np.exp(-(y[2] - p[k + 2]) / p[k + 3])
    qbar = 0.5 * rho * y[0] * y[0]
    scale = 1.0
    if p[k + 4] != 0.0:
        scale = min(qbar_trim / max(qbar, 0.5 * qbar_trim), 2.0)
        out[1] = p[n + 1] + scale * (out[1] - p[n + 1])
    out[2] = e_v
    out[3] = e_h
    out[4] = qbar
    out[5] = scale
    return out


_deriv = controller_function(_deriv_py)
_output = controller_function(_output_py)


def design(
    trim_point: TrimPoint | None = None,
    *,
    max_deviations: dict | None = None,
    max_inputs: dict | None = None,
    schedule_dynamic_pressure: bool = False,
) -> Controller:
    """Design the LQR-with-integral test controller at a trim point.

    Parameters
    ----------
    trim_point : TrimPoint, optional
        A successful trim (default: 7846.4 ft/s, 85 000 ft, level, ``"flexible"`` set). The
        design linearizes the trim point's own parameter set.
    max_deviations : dict, optional
        Overrides of :data:`DEFAULT_MAX_DEVIATIONS` (Bryson maxima, state units).
    max_inputs : dict, optional
        Overrides of :data:`DEFAULT_MAX_INPUTS`.
    schedule_dynamic_pressure : bool, optional
        Scale the elevator deviation by ``qbar_trim / qbar`` (clipped to [0.5, 2]).

    Returns
    -------
    Controller
        States ``int_e_V`` [ft], ``int_e_h`` [ft s]; diagnostics ``e_V`` [ft/s], ``e_h`` [ft],
        ``qbar_ctrl`` [lbf/ft^2] and ``gain_scale`` [-].

    Examples
    --------
    >>> ctrl = design()
    >>> ctrl.state_names, ctrl.diagnostic_names[:2]
    (('int_e_V', 'int_e_h'), ('e_V', 'e_h'))
    """
    if trim_point is None:
        trim_point = trim(7846.4, 85000.0, 0.0, "flexible", throw=True)
    if not trim_point.success:
        raise ValueError(f"cannot design at a failed trim: {trim_point.message}")
    dev = dict(DEFAULT_MAX_DEVIATIONS)
    dev.update(max_deviations or {})
    umax = dict(DEFAULT_MAX_INPUTS)
    umax.update(max_inputs or {})
    names = list(physics.STATE_NAMES) + ["int_e_V", "int_e_h"]
    Q = np.diag([1.0 / dev[n] ** 2 for n in names])
    R = np.diag([1.0 / umax[n] ** 2 for n in physics.INPUT_NAMES])
    lin = linearize(None, trim_point)
    C = np.zeros((2, _NX))
    C[0, _IV] = 1.0
    C[1, _IH] = 1.0
    K, _, poles = ct.lqr(lin.system, Q, R, integral_action=C)
    K = np.asarray(K)
    pv = trim_point.params.vector
    qbar_trim = float(physics.outputs(trim_point.states, trim_point.inputs, pv)[6])
    p = np.zeros(_NP)
    p[_P_XTRIM : _P_XTRIM + _NX] = trim_point.states
    p[_P_UTRIM : _P_UTRIM + 2] = trim_point.inputs
    p[_P_K : _P_K + _NK] = K.reshape(-1)
    p[_P_QBAR] = qbar_trim
    p[_P_RHO0] = pv[layout.RHO0]
    p[_P_H0] = pv[layout.H0]
    p[_P_HS] = pv[layout.SCALE_HEIGHT]
    p[_P_SCHEDULE] = 1.0 if schedule_dynamic_pressure else 0.0
    return Controller(
        name="lqr_integral" + ("_qbar" if schedule_dynamic_pressure else ""),
        deriv=_deriv,
        output=_output,
        params=p,
        z0=np.zeros(2),
        state_names=("int_e_V", "int_e_h"),
        diagnostic_names=("e_V", "e_h", "qbar_ctrl", "gain_scale"),
        provenance={
            "design": "fahvctl.designs.lqr_integral",
            "method": "ct.lqr with integral_action on V and h, Bryson weights",
            "trim": {
                "velocity": trim_point.velocity,
                "altitude": trim_point.altitude,
                "gamma": trim_point.gamma,
                "parameters": trim_point.params.provenance(),
            },
            "max_deviations": dev,
            "max_inputs": umax,
            "schedule_dynamic_pressure": bool(schedule_dynamic_pressure),
            "closed_loop_poles_max_real": float(np.max(np.real(poles))),
            "gain": K.tolist(),
            "gain_state_order": names,
            "qbar_trim": qbar_trim,
            "degrees_note": f"trim alpha {math.degrees(trim_point.alpha):.4f} deg",
        },
    )
