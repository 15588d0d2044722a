"""Per-channel actuator effectiveness and bias estimators (controller-side, compiled, sampled).

Every estimator sees only what the controller sees: the measured plant state ``y`` at the
samples and the commands it sent. Over one sample ``[t_{k-1}, t_k]`` the actuator holds the
*applied* input ``a_i``; the hypothesis is the affine channel model

    a_i = E_i sat(u_i) + b_i,

with ``u_i`` the command sent at ``t_{k-1}`` and ``sat`` the actuator's saturation (its limits
are in the parameter set the controller is designed on). A healthy channel has ``E = 1``,
``b = 0``; a loss of effectiveness ``b = 0``, ``E < 1``; a bias ``E = 1``, ``b != 0``; a stuck
channel ``E = 0``, ``b`` = the locked value; a floating one ``E = 0``, ``b = 0``.

The applied input is seen through the two places where each input enters the model alone
(docs/fdi.md s2):

- ``Phi_c`` drives only the engine states: ``Phi'' = -2 zeta_n omega_n Phi' - omega_n^2 (Phi -
  Phi_c)``, linear with constant coefficients, discretized exactly for a held input:
  ``s_k = A_d s_{k-1} + B_d a_1`` with ``s = (Phi, Phi')``;
- ``delta_e`` enters the pitch rate linearly: ``Q' = f_Q(x) + M_de(x) delta_e`` with
  ``M_de = qbar S c (c_e + c_m,dc k_ec) / I_yy``; one Euler step,
  ``Q_k = Q_{k-1} + T (f_Q(x_{k-1}) + M_de(x_{k-1}) a_2)``.

Two estimators use these models:

- :func:`rls_step`: recursive least squares with exponential forgetting on the one-sample
  "measured applied input" ``m_i`` (:func:`applied_measurements`), regressor ``(sat(u_i), 1)``;
- :func:`kf_step`: a Kalman filter whose state is the channel's plant states augmented with
  ``(E_i, b_i)`` as random walks, measuring ``(Phi, Phi')`` or ``Q``. Given the command the
  model is affine in the augmented state, so the extended Kalman filter's Jacobian is exact
  and the filter is the EKF of that model.

Persistence of excitation: ``E`` and ``b`` separate only when ``sat(u_i)`` varies; in steady
flight only the applied value ``E u + b`` is identified (docs/fdi.md s4).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from fahvctl.model import physics
from fahvctl.model.signals import X_PHI, X_PHI_DOT, X_Q

__all__ = [
    "engine_discretization",
    "pitch_channel",
    "applied_measurements",
    "rls_step",
    "kf_step",
    "KF1_N",
    "KF2_N",
]

_JIT = {"cache": True, "error_model": "numpy"}

KF1_N = 4
"""Engine-channel filter state: ``(Phi, Phi', E_1, b_1)``."""
KF2_N = 3
"""Elevator-channel filter state: ``(Q, E_2, b_2)``."""


def engine_discretization(omega_n: float, zeta_n: float, sample_time: float):
    """Exact zero-order-hold discretization of the engine model.

    Parameters
    ----------
    omega_n : float
        Engine natural frequency [rad/s].
    zeta_n : float
        Engine damping [-].
    sample_time : float
        Sample period [s].

    Returns
    -------
    A_d : ndarray, shape (2, 2)
        State transition of ``(Phi, Phi')`` over one sample.
    B_d : ndarray, shape (2,)
        Response of ``(Phi, Phi')`` to a unit ``Phi_c`` held over the sample.

    Examples
    --------
    >>> A_d, B_d = engine_discretization(5.0, 0.7, 1e-3)
    >>> bool(abs(B_d[1] - 25.0e-3) < 1e-4)  # ~ omega_n^2 T for a short sample
    True
    """
    from scipy.linalg import expm

    a = np.array([[0.0, 1.0], [-(omega_n**2), -2.0 * zeta_n * omega_n]])
    b = np.array([0.0, omega_n**2])
    m = np.zeros((3, 3))
    m[:2, :2] = a * sample_time
    m[:2, 2] = b * sample_time
    e = expm(m)
    return e[:2, :2].copy(), e[:2, 2].copy()


@njit(**_JIT)
def pitch_channel(y, p_vehicle):
    """Elevator-free pitch acceleration and elevator effectiveness at state ``y``.

    Returns
    -------
    f_Q : float
        ``Q'`` with ``delta_e = 0`` [rad/s^2].
    M_de : float
        ``dQ'/d delta_e`` [1/s^2] (``Q'`` is affine in ``delta_e``).
    """
    d0 = physics.derivatives(
        y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11], y[12],
        0.0, 0.0, p_vehicle,
    )  # fmt: skip
    d1 = physics.derivatives(
        y[0], y[1], y[2], y[3], y[4], y[5], y[6], y[7], y[8], y[9], y[10], y[11], y[12],
        0.0, 1.0, p_vehicle,
    )  # fmt: skip
    return d0[X_Q], d1[X_Q] - d0[X_Q]


@njit(**_JIT)
def applied_measurements(y_prev, y, p_vehicle, a_d, b_d, sample_time, out):
    """One-sample measurements of the applied inputs over ``[t_{k-1}, t_k]``.

    Parameters
    ----------
    y_prev, y : ndarray, shape (13,)
        Measured states at ``t_{k-1}`` and ``t_k``.
    p_vehicle : ndarray
        Parameter vector of the controller's model.
    a_d : ndarray, shape (4,)
        Engine ``A_d`` row-major.
    b_d : ndarray, shape (2,)
        Engine ``B_d``.
    sample_time : float
        T [s].
    out : ndarray, shape (4,)
        Written: ``(m_1, m_2, M_de, f_Q)``; ``m_i`` the least-squares applied input of
        channel i [-, rad]; ``M_de`` [1/s^2] and ``f_Q`` [rad/s^2] at ``y_prev``.
    """
    r0 = y[X_PHI] - (a_d[0] * y_prev[X_PHI] + a_d[1] * y_prev[X_PHI_DOT])
    r1 = y[X_PHI_DOT] - (a_d[2] * y_prev[X_PHI] + a_d[3] * y_prev[X_PHI_DOT])
    out[0] = (b_d[0] * r0 + b_d[1] * r1) / (b_d[0] * b_d[0] + b_d[1] * b_d[1])
    f_q, m_de = pitch_channel(y_prev, p_vehicle)
    if abs(m_de) > 0.0:
        out[1] = ((y[X_Q] - y_prev[X_Q]) / sample_time - f_q) / m_de
    else:
        out[1] = 0.0
    out[2] = m_de
    out[3] = f_q


@njit(**_JIT)
def rls_step(theta, cov, u, m, forgetting, theta_new, cov_new):
    """One step of recursive least squares with forgetting on ``m = E u + b``.

    Parameters
    ----------
    theta : ndarray, shape (2,)
        ``(E, b)`` before the step.
    cov : ndarray, shape (3,)
        Symmetric 2x2 covariance ``(P_11, P_12, P_22)`` [in units of the measurement
        variance].
    u : float
        Regressor: the saturated command of the channel.
    m : float
        Measured applied input.
    forgetting : float
        lambda in (0, 1]; the memory is about ``T / (1 - lambda)`` seconds.
    theta_new, cov_new : ndarray
        Written.
    """
    p11, p12, p22 = cov[0], cov[1], cov[2]
    pphi0 = p11 * u + p12
    pphi1 = p12 * u + p22
    denom = forgetting + u * pphi0 + pphi1
    k0 = pphi0 / denom
    k1 = pphi1 / denom
    err = m - (theta[0] * u + theta[1])
    theta_new[0] = theta[0] + k0 * err
    theta_new[1] = theta[1] + k1 * err
    cov_new[0] = (p11 - k0 * pphi0) / forgetting
    cov_new[1] = (p12 - k0 * pphi1) / forgetting
    cov_new[2] = (p22 - k1 * pphi1) / forgetting


@njit(**_JIT)
def kf_step(xi, cov, n, f, g, z, nz, q, r, xi_new, cov_new):
    """One predict-and-update step of a Kalman filter measuring the first ``nz`` states.

    Parameters
    ----------
    xi : ndarray, shape (n,)
        State estimate at ``t_{k-1}``.
    cov : ndarray, shape (n * n,)
        Its covariance, row-major.
    n : int
        State dimension.
    f : ndarray, shape (n * n,)
        Transition matrix over the sample, row-major (exact for the affine model).
    g : ndarray, shape (n,)
        Known input term of the transition.
    z : ndarray, shape (nz,)
        Measurement at ``t_k`` of the first ``nz`` states.
    nz : int
        1 or 2.
    q : ndarray, shape (n,)
        Diagonal process noise per sample.
    r : ndarray, shape (nz,)
        Diagonal measurement noise variance.
    xi_new, cov_new : ndarray
        Written: the updated estimate and covariance.
    """
    fm = f.copy().reshape((n, n))
    pm = cov.copy().reshape((n, n))
    xi = xi.copy()
    xp = fm @ xi + g
    pp = fm @ pm @ fm.T
    for i in range(n):
        pp[i, i] += q[i]
    s = pp[:nz, :nz].copy()
    for i in range(nz):
        s[i, i] += r[i]
    if nz == 1:
        sinv = np.empty((1, 1))
        sinv[0, 0] = 1.0 / s[0, 0]
    else:
        det = s[0, 0] * s[1, 1] - s[0, 1] * s[1, 0]
        sinv = np.empty((2, 2))
        sinv[0, 0] = s[1, 1] / det
        sinv[1, 1] = s[0, 0] / det
        sinv[0, 1] = -s[0, 1] / det
        sinv[1, 0] = -s[1, 0] / det
    gain = np.ascontiguousarray(pp[:, :nz]) @ sinv
    innov = z[:nz] - xp[:nz]
    xu = xp + gain @ innov
    pu = pp - gain @ np.ascontiguousarray(pp[:nz, :])
    pu = 0.5 * (pu + pu.T)
    for i in range(n):
        xi_new[i] = xu[i]
        for j in range(n):
            cov_new[i * n + j] = pu[i, j]
