"""Fault detection (two-sided CUSUM) and isolation (generalized likelihood ratio over kinds).

Detection, per channel i, on the normalized parity residual ``z_k = (m_k - sat(u_k)) /
sigma_i`` (``m`` the one-sample measured applied input of :mod:`fahvctl.designs.fdi_estimators`,
``sigma_i`` its standard deviation on a healthy channel)::

    g+_k = max(0, g+_{k-1} + z_k - nu),   g-_k = max(0, g-_{k-1} - z_k - nu),
    alarm when max(g+, g-) > h.

``nu`` is half the smallest shift (in sigmas) the test is tuned for; ``h`` comes from a target
mean time between false alarms by Siegmund's approximation of the in-control average run
length (:func:`cusum_threshold`), valid for independent Gaussian residuals. The study then
*measures* the false-alarm rate on seeded fault-free runs (docs/fdi.md s3).

Isolation, after an alarm, fits each fault kind to the samples since the alarm by least
squares on ``m = a(u)`` (:func:`isolation_fits`):

- none: ``a = u``; loss of effectiveness: ``a = E u``; bias: ``a = u + b``;
- stuck: ``a = c``; float: ``a = 0``.

The smallest residual sum of squares wins once it is below every other one by the margin
``llr_margin`` (in units of ``sigma^2``: twice the log-likelihood ratio); until then the
decision is *pending*, and it is reported as *ambiguous* when the window ends without a clear
winner (for example a stuck channel whose command does not move: ``E u`` and ``c`` then fit
equally well).
"""

from __future__ import annotations

import math

from numba import njit

from fahvctl.sim.signals import (
    FAULT_BIAS,
    FAULT_FLOAT,
    FAULT_LOSS_OF_EFFECTIVENESS,
    FAULT_NONE,
    FAULT_STUCK,
)

__all__ = [
    "ISOLATION_PENDING",
    "ISOLATION_AMBIGUOUS",
    "KIND_LABELS",
    "kind_label",
    "siegmund_arl",
    "cusum_threshold",
    "cusum_step",
    "isolation_fits",
    "N_SUMS",
]

_JIT = {"cache": True, "error_model": "numpy"}

ISOLATION_PENDING = -1.0
"""Decision code: alarm raised, not enough evidence yet."""
ISOLATION_AMBIGUOUS = -2.0
"""Decision code: the window ended with two kinds explaining the data equally well."""

KIND_LABELS = {
    -2: "ambiguous",
    -1: "pending",
    FAULT_NONE: "none",
    FAULT_LOSS_OF_EFFECTIVENESS: "loss_of_effectiveness",
    FAULT_STUCK: "stuck",
    FAULT_FLOAT: "float",
    FAULT_BIAS: "bias",
}
"""Decision codes (the actuator table's fault codes, plus the two above) and their labels."""

N_SUMS = 6
"""Running sums kept per channel for isolation: n, S_u, S_m, S_uu, S_um, S_mm."""


def kind_label(code: float) -> str:
    """Label of an isolation decision code (see :data:`KIND_LABELS`)."""
    return KIND_LABELS.get(int(round(code)), "unknown")


def siegmund_arl(nu: float, h: float) -> float:
    """In-control average run length [samples] of a one-sided CUSUM on N(0, 1) residuals.

    Siegmund's approximation, ``(exp(2 nu b) - 2 nu b - 1) / (2 nu^2)`` with ``b = h + 1.166``.

    Examples
    --------
    >>> round(siegmund_arl(0.5, 4.0))  # two-sided: half, ~168 (Montgomery, Table 9.10)
    338
    """
    b = h + 1.166
    x = 2.0 * nu * b
    return (math.exp(x) - x - 1.0) / (2.0 * nu * nu)


def cusum_threshold(nu: float, false_alarms_per_hour: float, sample_time: float) -> float:
    """Threshold ``h`` [sigmas] of the two-sided CUSUM for a target false-alarm rate.

    Parameters
    ----------
    nu : float
        Drift (reference value) [sigmas], > 0.
    false_alarms_per_hour : float
        Target mean number of false alarms per hour of healthy flight, per channel.
    sample_time : float
        Sample period [s].

    Returns
    -------
    float
        ``h`` such that the two-sided in-control run length (half the one-sided one) is
        ``3600 / (rate T)`` samples.
    """
    if not (nu > 0 and false_alarms_per_hour > 0 and sample_time > 0):
        raise ValueError("nu, false_alarms_per_hour and sample_time must be positive")
    target = 2.0 * 3600.0 / (false_alarms_per_hour * sample_time)  # one-sided ARL [samples]
    lo, hi = 0.0, 1.0
    while siegmund_arl(nu, hi) < target:
        hi *= 2.0
    for _ in range(100):
        mid = 0.5 * (lo + hi)
        if siegmund_arl(nu, mid) < target:
            lo = mid
        else:
            hi = mid
    return hi


@njit(**_JIT)
def cusum_step(g_pos, g_neg, z, nu):
    """One step of the two-sided CUSUM; returns ``(g+, g-)``."""
    gp = g_pos + z - nu
    gn = g_neg - z - nu
    return (gp if gp > 0.0 else 0.0), (gn if gn > 0.0 else 0.0)


@njit(**_JIT)
def isolation_fits(sums, sse, params):
    """Least-squares fit of every fault kind to the running sums of one channel.

    Parameters
    ----------
    sums : ndarray, shape (N_SUMS,)
        ``(n, S_u, S_m, S_uu, S_um, S_mm)`` over the samples since the alarm.
    sse : ndarray, shape (5,)
        Written: residual sums of squares of none, loss of effectiveness, stuck, float,
        bias (indexed by the fault codes 0-4).
    params : ndarray, shape (5,)
        Written: the fitted parameter of each kind (none: 1; E; stuck value c; float: 0; b).
    """
    n, su, sm, suu, sum_, smm = sums[0], sums[1], sums[2], sums[3], sums[4], sums[5]
    sse[FAULT_NONE] = smm - 2.0 * sum_ + suu
    params[FAULT_NONE] = 1.0
    if suu > 0.0:
        e = sum_ / suu
        sse[FAULT_LOSS_OF_EFFECTIVENESS] = smm - sum_ * sum_ / suu
    else:
        e = 1.0
        sse[FAULT_LOSS_OF_EFFECTIVENESS] = smm
    params[FAULT_LOSS_OF_EFFECTIVENESS] = e
    if n > 0.0:
        c = sm / n
        b = (sm - su) / n
    else:
        c = 0.0
        b = 0.0
    sse[FAULT_STUCK] = smm - n * c * c
    params[FAULT_STUCK] = c
    sse[FAULT_FLOAT] = smm
    params[FAULT_FLOAT] = 0.0
    sse[FAULT_BIAS] = smm - 2.0 * sum_ + suu - n * b * b
    params[FAULT_BIAS] = b
