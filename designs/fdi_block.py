"""The fault detection, isolation and estimation block run inside a controller, once a sample.

:func:`fdi_step` is compiled scalar code over flat arrays, called by the active and passive
fault-tolerant controllers of :mod:`fahvctl.designs.ftc` after their base law. Its inputs are
the contract's: the measured state ``y``, the time, its own state (which holds the previous
sample's measurement and command) and its parameters. It never sees the actuator table.

Per sample ``k`` (both channels, ``i = 1`` for ``Phi_c``, ``2`` for ``delta_e``):

1. the one-sample applied-input measurements ``m_i`` over ``[t_{k-1}, t_k]``
   (:func:`fahvctl.designs.fdi_estimators.applied_measurements`);
2. the two estimators of ``(E_i, b_i)``: RLS with forgetting and the augmented Kalman filter;
3. the CUSUM on ``z_i = (m_i - sat(u_i)) / sigma_i`` and, after an alarm, the running sums
   and the isolation decision (:mod:`fahvctl.designs.fdi_detect`);
4. with reconfiguration on, once a channel is isolated as a loss of effectiveness or a bias,
   the base law's command ``u_i`` is replaced by ``(u_i - b_hat_i) / E_hat_i`` so that the
   applied input ``E u + b`` equals what the law asked for. A stuck or floating channel is
   not compensated (with two inputs and two tracked outputs there is no redundancy left).

A discrete update ``x+ = f(x)`` is written for the engine's forward Euler as
``dx = (f(x) - x) / T``; the block checks the actual period against its ``T`` and raises
``fdi_T_mismatch`` when they differ (its memory is then wrong, and it stops compensating).

Measurement noise comes from the engine's sensor block (:mod:`fahvctl.sim.sensors`); the
block's tuning only states the noise it is designed for. A state the sensors do not measure
(NaN in ``y``) is replaced, in the block's model only, by its trim value (the elastic states
of :func:`fahvctl.sim.sensors.flight_sensors`): their contribution to the pitch moment then
goes into the residual as model error.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from fahvctl.designs.fdi_detect import (
    ISOLATION_AMBIGUOUS,
    ISOLATION_PENDING,
    N_SUMS,
    cusum_step,
    isolation_fits,
)
from fahvctl.designs.fdi_estimators import (
    KF1_N,
    KF2_N,
    applied_measurements,
    kf_step,
    rls_step,
)
from fahvctl.model.signals import X_PHI, X_PHI_DOT, X_Q
from fahvctl.sim.signals import (
    FAULT_BIAS,
    FAULT_LOSS_OF_EFFECTIVENESS,
    FAULT_NONE,
    FAULT_STUCK,
)

_JIT = {"cache": True, "error_model": "numpy"}

# ---- parameter layout (the block's own parameters start the controller's vector) ----
F_T = 0  # sample time [s]
F_UNUSED = 1  # (reserved)
F_XTRIM = 2  # 13 trim states: stand-ins for the states the sensors do not measure
F_UMIN = 15  # 2 lower input limits
F_UMAX = 17  # 2 upper input limits
F_AD = 19  # engine A_d, 4 row-major
F_BD = 23  # engine B_d, 2
F_SIGMA = 25  # 2 residual standard deviations [-, rad]
F_NU = 27  # 2 CUSUM drifts [sigmas]
F_H = 29  # 2 CUSUM thresholds [sigmas]
F_WINDOW_MIN = 31  # isolation: least time of data after the alarm [s]
F_WINDOW = 32  # isolation: time after the alarm when a tie is reported ambiguous [s]
F_MARGIN = 33  # isolation: score margin [sigma^2] (2 x log-likelihood ratio)
F_LAMBDA = 34  # RLS forgetting factor per block
F_RLS_P0 = 35  # RLS initial covariance (E and b)
F_KF_Q = 36  # 5 process-noise intensities: Phi, Phi', Q [units^2/s], E [1/s], b [units^2/s]
F_KF_R = 41  # 3 measurement variances Phi, Phi', Q
F_KF_P0 = 44  # 2 initial variances of E and b
F_RECONFIGURE = 46  # 1: active (compensate); 0: monitor only
F_ESTIMATOR = 47  # the estimate used to compensate: 0 RLS, 1 Kalman filter, 2 isolation fit
F_E_MIN = 48  # lower clip of E_hat in the compensation
F_T_ARM = 49  # detection armed from this time [s]
F_BLOCK = 50  # isolation: samples averaged into one block
F_ISO_FLOOR = 51  # 2 isolation floors of the block residual [-, rad] (model/rounding error)
F_VEHICLE = 53  # start of the vehicle parameter vector (the block's model)
N_FDI_PARAMETERS = F_VEHICLE
"""Length of the block's parameters before the vehicle vector."""

# ---- state layout (offsets within the block's state) ----
S_STARTED = 0
S_T_PREV = 1
S_U_PREV = 2  # 2 saturated commands sent at the previous sample
S_Y_PREV = 4  # 13 measured states at the previous sample
S_RLS = 17  # per channel: E, b, P11, P12, P22 (5 each)
S_KF1 = 27  # xi (4) + P (16)
S_KF2 = 47  # xi (3) + P (9)
S_G = 59  # g+_1, g-_1, g+_2, g-_2
S_ALARM = 63  # 2 flags
S_T_ALARM = 65  # 2 alarm times [s]
S_SUMS = 67  # 2 x N_SUMS isolation sums
S_KIND = 79  # 2 decisions (fault codes, or pending / ambiguous)
S_T_KIND = 81  # 2 times of the latest decision change [s]
S_KIND_PARAM = 83  # 2 fitted parameters of the decided kind
S_T_MISMATCH = 85  # nonzero once the engine's period differed from F_T
S_BLOCK = 86  # per channel: samples in the open block, its sum of u, its sum of m
S_EBLOCK = 92  # the same, always open, for the RLS estimator
N_FDI_STATES = 98

_CH = ("Phi_c", "delta_e")
FDI_STATE_NAMES = (
    ("fdi_started", "fdi_t_prev", "fdi_u_prev_Phi_c", "fdi_u_prev_delta_e")
    + tuple(f"fdi_y_prev_{i}" for i in range(13))
    + tuple(f"rls_{q}_{c}" for c in _CH for q in ("E", "b", "P11", "P12", "P22"))
    + ("kf_Phi", "kf_Phi_dot", "kf_E_Phi_c", "kf_b_Phi_c")
    + tuple(f"kf1_P{i}" for i in range(16))
    + ("kf_Q", "kf_E_delta_e", "kf_b_delta_e")
    + tuple(f"kf2_P{i}" for i in range(9))
    + ("cusum_pos_Phi_c", "cusum_neg_Phi_c", "cusum_pos_delta_e", "cusum_neg_delta_e")
    + ("alarm_Phi_c", "alarm_delta_e", "t_alarm_Phi_c", "t_alarm_delta_e")
    + tuple(f"iso_{q}_{c}" for c in _CH for q in ("n", "Su", "Sm", "Suu", "Sum", "Smm"))
    + ("kind_Phi_c", "kind_delta_e", "t_kind_Phi_c", "t_kind_delta_e")
    + ("kind_param_Phi_c", "kind_param_delta_e", "fdi_T_mismatch")
    + tuple(f"block_{q}_{c}" for c in _CH for q in ("n", "Su", "Sm"))
    + tuple(f"rls_block_{q}_{c}" for c in _CH for q in ("n", "Su", "Sm"))
)
"""Names of the block's states, appended to the base law's."""

FDI_DIAGNOSTIC_NAMES = (
    "m_Phi_c",
    "m_delta_e",
    "z_Phi_c",
    "z_delta_e",
    "Phi_c_law",
    "delta_e_law",
)
"""Diagnostics appended to the base law's: the applied-input measurements [-, rad], the
normalized residuals [sigmas] and the base law's commands before compensation."""
N_FDI_DIAGNOSTICS = len(FDI_DIAGNOSTIC_NAMES)

assert len(FDI_STATE_NAMES) == N_FDI_STATES


def initial_state(p_fdi: np.ndarray, trim_states: np.ndarray, trim_inputs: np.ndarray):
    """The block's initial state: estimators at the healthy values, no alarm."""
    z = np.zeros(N_FDI_STATES)
    z[S_U_PREV : S_U_PREV + 2] = trim_inputs
    z[S_Y_PREV : S_Y_PREV + 13] = trim_states
    p0 = p_fdi[F_RLS_P0]
    for c in range(2):
        o = S_RLS + 5 * c
        z[o : o + 5] = (1.0, 0.0, p0, 0.0, p0)
    z[S_KF1 : S_KF1 + 4] = (trim_states[X_PHI], trim_states[X_PHI_DOT], 1.0, 0.0)
    p1 = np.diag([p_fdi[F_KF_R], p_fdi[F_KF_R + 1], p_fdi[F_KF_P0], p_fdi[F_KF_P0 + 1]])
    z[S_KF1 + 4 : S_KF1 + 20] = p1.reshape(-1)
    z[S_KF2 : S_KF2 + 3] = (trim_states[X_Q], 1.0, 0.0)
    p2 = np.diag([p_fdi[F_KF_R + 2], p_fdi[F_KF_P0], p_fdi[F_KF_P0 + 1]])
    z[S_KF2 + 3 : S_KF2 + 12] = p2.reshape(-1)
    z[S_KIND : S_KIND + 2] = FAULT_NONE
    return z


@njit(**_JIT)
def fill_unmeasured(y, p, out):
    """Copy ``y`` into ``out``, with each unmeasured (NaN) state replaced by its trim value.

    Returns
    -------
    int
        Channels whose own states are measured, as bits: 1 the engine channel (``Phi`` and
        ``Phi'``), 2 the elevator channel (``Q``). A channel without them is not observed: its
        residual is not formed and it raises no alarm.
    """
    for i in range(13):
        v = y[i]
        out[i] = p[F_XTRIM + i] if math.isnan(v) else v
    seen = 0
    if not (math.isnan(y[X_PHI]) or math.isnan(y[X_PHI_DOT])):
        seen += 1
    if not math.isnan(y[X_Q]):
        seen += 2
    return seen


@njit(**_JIT)
def _sat(u, lo, hi):
    return lo if u < lo else (hi if u > hi else u)


@njit(**_JIT)
def _decide(zf, c, p, t):
    """Isolation decision of channel c from its running sums of block means.

    Each kind's score is ``n log(SSE / n) + margin k`` (the generalized likelihood ratio of a
    Gaussian model with unknown variance, ``k`` fitted parameters, ``n`` blocks); the best
    kind is decided once every other scores higher by ``margin / 2``.

    Returns
    -------
    (new decision, fitted parameter of the best kind, previous decision)
    """
    sums = zf[S_SUMS + N_SUMS * c : S_SUMS + N_SUMS * (c + 1)]
    sse = np.empty(5)
    fit = np.empty(5)
    isolation_fits(sums, sse, fit)
    n = sums[0]
    margin = p[F_MARGIN]
    floor = n * p[F_ISO_FLOOR + c] ** 2
    score = np.empty(5)
    for i in range(5):
        score[i] = n * math.log((max(sse[i], 0.0) + floor) / n)
    # nested kinds (float in LOE and stuck; none in LOE and bias) win unless the fitted
    # parameter pays for itself
    score[FAULT_LOSS_OF_EFFECTIVENESS] += margin
    score[FAULT_STUCK] += margin
    score[FAULT_BIAS] += margin
    best = 0
    for i in range(1, 5):
        if score[i] < score[best]:
            best = i
    second = np.inf
    for i in range(5):
        if i != best and score[i] < second:
            second = score[i]
    elapsed = t - zf[S_T_ALARM + c]
    old = zf[S_KIND + c]
    if second - score[best] > 0.5 * margin:
        new = float(best)
    elif elapsed >= p[F_WINDOW]:
        new = ISOLATION_AMBIGUOUS
    else:
        new = ISOLATION_PENDING
    return new, fit[best], old


@njit(**_JIT)
def fdi_step(t, zf, y, p, dzf, out, u_law, diag, seen):
    """Advance the block one sample and write the compensated commands.

    Parameters
    ----------
    t : float
        Time [s].
    zf : ndarray, shape (N_FDI_STATES,)
        The block's state (read only).
    y : ndarray, shape (13,)
        Measured state, unmeasured entries filled (:func:`fill_unmeasured`).
    p : ndarray
        The block's parameters followed by the vehicle vector at ``F_VEHICLE``.
    dzf : ndarray, shape (N_FDI_STATES,)
        Written: the state rate for the engine's forward Euler.
    out : ndarray, shape (2,)
        Written: the commands sent.
    u_law : ndarray, shape (2,)
        The base law's commands.
    diag : ndarray, shape (N_FDI_DIAGNOSTICS,)
        Written: :data:`FDI_DIAGNOSTIC_NAMES`.
    seen : int
        Observed channels, from :func:`fill_unmeasured`.
    """
    T = p[F_T]
    pv = p[F_VEHICLE:]
    new = zf.copy()
    meas = np.zeros(4)
    zres = np.zeros(2)
    if zf[S_STARTED] != 0.0:
        if abs((t - zf[S_T_PREV]) - T) > 1e-6 * T:
            new[S_T_MISMATCH] = 1.0
        y_prev = zf[S_Y_PREV : S_Y_PREV + 13]
        applied_measurements(y_prev, y, pv, p[F_AD : F_AD + 4], p[F_BD : F_BD + 2], T, meas)
        armed = t >= p[F_T_ARM]
        th = np.empty(2)
        cv = np.empty(3)
        for c in range(2):
            u = zf[S_U_PREV + c]
            m = meas[c]
            # RLS on block means (as the isolation, against the closed-loop correlation)
            eo = S_EBLOCK + 3 * c
            new[eo] += 1.0
            new[eo + 1] += u
            new[eo + 2] += m
            if new[eo] >= p[F_BLOCK]:
                o = S_RLS + 5 * c
                ub = new[eo + 1] / new[eo]
                mb = new[eo + 2] / new[eo]
                new[eo : eo + 3] = 0.0
                rls_step(zf[o : o + 2], zf[o + 2 : o + 5], ub, mb, p[F_LAMBDA], th, cv)
                new[o : o + 2] = th
                new[o + 2 : o + 5] = cv
            sigma = p[F_SIGMA + c]
            observed = (seen >> c) & 1
            zres[c] = (m - u) / sigma if observed else 0.0
            if armed and observed:
                gp, gn = cusum_step(zf[S_G + 2 * c], zf[S_G + 2 * c + 1], zres[c], p[F_NU + c])
                new[S_G + 2 * c] = gp
                new[S_G + 2 * c + 1] = gn
                if zf[S_ALARM + c] == 0.0 and max(gp, gn) > p[F_H + c]:
                    new[S_ALARM + c] = 1.0
                    new[S_T_ALARM + c] = t
                    new[S_KIND + c] = ISOLATION_PENDING
                    new[S_T_KIND + c] = t
            if zf[S_ALARM + c] != 0.0:
                # isolation on block means: averaging removes most of the closed-loop
                # correlation between the command's noise and the measurement's
                bo = S_BLOCK + 3 * c
                new[bo] += 1.0
                new[bo + 1] += u
                new[bo + 2] += m
                if new[bo] >= p[F_BLOCK]:
                    ub = new[bo + 1] / new[bo]
                    mb = new[bo + 2] / new[bo]
                    new[bo : bo + 3] = 0.0
                    so = S_SUMS + N_SUMS * c
                    new[so] += 1.0
                    new[so + 1] += ub
                    new[so + 2] += mb
                    new[so + 3] += ub * ub
                    new[so + 4] += ub * mb
                    new[so + 5] += mb * mb
                    if new[so] * p[F_BLOCK] * T >= p[F_WINDOW_MIN]:
                        kind, param, old = _decide(new, c, p, t)
                        if kind != old:
                            new[S_KIND + c] = kind
                            new[S_T_KIND + c] = t
                        new[S_KIND_PARAM + c] = param
        # Kalman filters: engine channel (Phi, Phi', E1, b1), elevator channel (Q, E2, b2)
        u1 = zf[S_U_PREV]
        f1 = np.zeros(16)  # rows (Phi, Phi', E1, b1): [A_d, B_d u, B_d; 0, I]
        f1[0] = p[F_AD]
        f1[1] = p[F_AD + 1]
        f1[2] = p[F_BD] * u1
        f1[3] = p[F_BD]
        f1[4] = p[F_AD + 2]
        f1[5] = p[F_AD + 3]
        f1[6] = p[F_BD + 1] * u1
        f1[7] = p[F_BD + 1]
        f1[10] = 1.0
        f1[15] = 1.0
        q1 = np.empty(4)
        q1[0] = p[F_KF_Q] * T
        q1[1] = p[F_KF_Q + 1] * T
        q1[2] = p[F_KF_Q + 3] * T
        q1[3] = p[F_KF_Q + 4] * T
        z1 = np.empty(2)
        z1[0] = y[X_PHI]
        z1[1] = y[X_PHI_DOT]
        x1 = np.empty(KF1_N)
        c1 = np.empty(KF1_N * KF1_N)
        kf_step(
            zf[S_KF1 : S_KF1 + 4], zf[S_KF1 + 4 : S_KF1 + 20], KF1_N, f1, np.zeros(4), z1, 2,
            q1, p[F_KF_R : F_KF_R + 2], x1, c1,
        )  # fmt: skip
        new[S_KF1 : S_KF1 + 4] = x1
        new[S_KF1 + 4 : S_KF1 + 20] = c1
        u2 = zf[S_U_PREV + 1]
        m_de = meas[2]
        f2 = np.zeros(9)
        f2[0] = 1.0
        f2[1] = T * m_de * u2
        f2[2] = T * m_de
        f2[4] = 1.0
        f2[8] = 1.0
        g2 = np.zeros(3)
        g2[0] = T * meas[3]
        # f_Q and M_de are evaluated at the measured state of t_{k-1} (exogenous inputs of
        # this filter); its own states are Q, E2 and b2
        xi2 = zf[S_KF2 : S_KF2 + 3]
        q2 = np.empty(3)
        q2[0] = p[F_KF_Q + 2] * T
        q2[1] = p[F_KF_Q + 3] * T
        q2[2] = p[F_KF_Q + 4] * T
        z2 = np.empty(1)
        z2[0] = y[X_Q]
        x2 = np.empty(KF2_N)
        c2 = np.empty(KF2_N * KF2_N)
        kf_step(
            xi2, zf[S_KF2 + 3 : S_KF2 + 12], KF2_N, f2, g2, z2, 1, q2,
            p[F_KF_R + 2 : F_KF_R + 3], x2, c2,
        )  # fmt: skip
        new[S_KF2 : S_KF2 + 3] = x2
        new[S_KF2 + 3 : S_KF2 + 12] = c2
    # compensation
    for c in range(2):
        u = u_law[c]
        kind = new[S_KIND + c]
        isolated = kind == FAULT_LOSS_OF_EFFECTIVENESS or kind == FAULT_BIAS
        # a period other than F_T corrupts the block's memory: it then never compensates
        if p[F_RECONFIGURE] != 0.0 and isolated and new[S_T_MISMATCH] == 0.0:
            if p[F_ESTIMATOR] == 2.0:  # the isolation's fit of the decided kind
                if kind == FAULT_LOSS_OF_EFFECTIVENESS:
                    e_hat = new[S_KIND_PARAM + c]
                    b_hat = 0.0
                else:
                    e_hat = 1.0
                    b_hat = new[S_KIND_PARAM + c]
            elif p[F_ESTIMATOR] == 0.0:
                e_hat = new[S_RLS + 5 * c]
                b_hat = new[S_RLS + 5 * c + 1]
            elif c == 0:
                e_hat = new[S_KF1 + 2]
                b_hat = new[S_KF1 + 3]
            else:
                e_hat = new[S_KF2 + 1]
                b_hat = new[S_KF2 + 2]
            if not e_hat >= p[F_E_MIN]:  # also NaN
                e_hat = p[F_E_MIN]
            if e_hat > 1.5:
                e_hat = 1.5
            if not math.isfinite(b_hat):
                b_hat = 0.0
            u = (u - b_hat) / e_hat
        out[c] = u
        new[S_U_PREV + c] = _sat(u, p[F_UMIN + c], p[F_UMAX + c])
    for i in range(13):
        new[S_Y_PREV + i] = y[i]
    new[S_STARTED] = 1.0
    new[S_T_PREV] = t
    for i in range(N_FDI_STATES):
        dzf[i] = (new[i] - zf[i]) / T
    diag[0] = meas[0]
    diag[1] = meas[1]
    diag[2] = zres[0]
    diag[3] = zres[1]
    diag[4] = u_law[0]
    diag[5] = u_law[1]
