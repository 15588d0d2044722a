"""Sampled derivative estimators and an extended-state observer, as compiled blocks.

Each estimator is a *discrete* update ``z_next = step(z, f, ...)`` at the controller's sample
time ``tau`` [s], where ``f`` is the sampled measurement. A controller keeps the estimator's
state inside its own state vector; the engine advances controller states by forward Euler,
``z[k+1] = z[k] + T dz``, so a controller that runs a discrete estimator writes
``dz = (z_next - z) / T`` (:func:`euler_rate`), which reproduces ``z_next`` up to rounding.

``z`` holds the estimates ``(f, f', ..., f^(n))`` (and, for the ESO, the lumped disturbance
after them). ``sig(x, a) = sign(x) |x|^a``. Tuning and accuracy: docs/sensors.md s3.

- :func:`levant_step`: Levant's arbitrary-order robust exact differentiator of order ``n``
  (non-recursive form), discretized as the *homogeneous discrete differentiator* of Livne and
  Levant (2014): each state also receives the Taylor terms ``sum_{j>=2} tau^j/j! z_{i+j}``, which
  keeps the continuous differentiator's accuracy at a finite sample time. It needs a bound
  ``L >= |f^(n+1)|``.
- :func:`hgo_step`: a linear high-gain observer (Khalil) on the chain of ``n + 1``
  integrators, gains ``a_i / e^i`` from the Hurwitz polynomial ``(s + 1)^(n + 1)``; forward Euler.
- :func:`eso_step`: Han's extended-state observer with Gao's bandwidth parameterization, for
  ``f^(n) = f0 + b u + d``: ``n`` chain states plus the lumped disturbance ``d``; gains
  ``beta_i = C(n + 1, i) omega^i``; forward Euler.

:func:`run_on_signal` runs any of them over a sampled signal (for the accuracy analysis,
``fahvctl.analysis.estimator_accuracy``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

__all__ = [
    "LEVANT_LAMBDAS",
    "KIND_LEVANT",
    "KIND_HGO",
    "KIND_ESO",
    "KINDS",
    "levant_step",
    "hgo_step",
    "eso_step",
    "euler_rate",
    "binomial_gains",
    "run_on_signal",
]

LEVANT_LAMBDAS = {
    1: (1.1, 1.5),
    2: (1.1, 2.12, 2.0),
    3: (1.1, 3.06, 4.16, 3.0),
    4: (1.1, 4.57, 9.30, 10.03, 5.0),
}
"""``(lambda_0, ..., lambda_n)`` of the non-recursive differentiator of order ``n``, the values
published by Levant (2017, 2018) (docs/sensors.md s3.1)."""

KIND_LEVANT = 1
KIND_HGO = 2
KIND_ESO = 3
KINDS = {"differentiator": KIND_LEVANT, "hgo": KIND_HGO, "eso": KIND_ESO}
"""Estimator names and their integer codes in compiled parameter vectors."""

_JIT = {"cache": True, "error_model": "numpy"}


@njit(**_JIT)
def _sig(x, a):
    if x > 0.0:
        return x**a
    if x < 0.0:
        return -((-x) ** a)
    return 0.0


@njit(**_JIT)
def levant_step(z, f, drive, L, lambdas, tau, z_next):
    """One step of the homogeneous discrete differentiator of order ``n = len(z) - 1``.

    Parameters
    ----------
    z : ndarray, shape (n + 1,)
        Estimates of ``(f, f', ..., f^(n))`` at this sample.
    f : float
        Measurement at this sample.
    drive : float
        Known part of ``f^(n+1)`` (0 for the model-free differentiator; the design model's
        ``f0 + b u`` for the model-aided one, docs/sensors.md s3.1).
    L : float
        Bound on ``|f^(n+1) - drive|`` [f's units / s^(n+1)].
    lambdas : ndarray, shape (n + 1,)
        ``(lambda_0, ..., lambda_n)`` (:data:`LEVANT_LAMBDAS`).
    tau : float
        Sample time [s].
    z_next : ndarray, shape (n + 1,)
        Destination: the estimates at the next sample.
    """
    n = z.size - 1
    e = z[0] - f
    for i in range(n + 1):
        if i < n:
            a = (n - i) / (n + 1.0)
            w = -lambdas[n - i] * L ** ((i + 1.0) / (n + 1.0)) * _sig(e, a) + z[i + 1]
        else:
            w = drive - lambdas[0] * L * (1.0 if e > 0.0 else (-1.0 if e < 0.0 else 0.0))
        acc = z[i] + tau * w
        term = tau
        for j in range(2, n - i + 1):
            term *= tau / j
            acc += term * z[i + j]
        z_next[i] = acc


@njit(**_JIT)
def hgo_step(z, f, drive, eps, gains, tau, z_next):
    """One forward-Euler step of the linear high-gain observer on ``n + 1`` integrators.

    ``zh_i' = zh_{i+1} + (a_{i+1} / eps^(i+1)) (f - zh_0)`` for ``i < n`` and
    ``zh_n' = phi0 + (a_{n+1} / eps^(n+1)) (f - zh_0)``, with ``phi0 = drive`` the nominal
    model of ``f^(n+1)`` (Khalil's form; 0 for a pure chain of integrators).

    Parameters
    ----------
    z : ndarray, shape (n + 1,)
        Estimates of ``(f, ..., f^(n))``.
    f : float
        Measurement.
    drive : float
        ``phi0``, the nominal ``f^(n+1)`` (0: none).
    eps : float
        The small parameter e [s] (bandwidth about 1/e).
    gains : ndarray, shape (n + 1,)
        ``a_1 .. a_{n+1}``, coefficients of a Hurwitz polynomial (:func:`binomial_gains`).
    tau : float
        Sample time [s].
    z_next : ndarray, shape (n + 1,)
        Destination.
    """
    n = z.size - 1
    e = f - z[0]
    scale = 1.0
    for i in range(n + 1):
        scale /= eps
        nxt = z[i + 1] if i < n else drive
        z_next[i] = z[i] + tau * (nxt + gains[i] * scale * e)


@njit(**_JIT)
def eso_step(z, f, drive, omega, gains, tau, z_next):
    """One forward-Euler step of the extended-state observer for ``f^(n) = drive + d``.

    Parameters
    ----------
    z : ndarray, shape (n + 1,)
        ``(f, ..., f^(n-1), d)``: the chain estimates and the lumped disturbance d.
    f : float
        Measurement.
    drive : float
        The known part of ``f^(n)``, ``f0 + b u`` (from the design model).
    omega : float
        Observer bandwidth [rad/s].
    gains : ndarray, shape (n + 1,)
        ``C(n + 1, i)`` for ``i = 1 .. n + 1`` (:func:`binomial_gains`).
    tau : float
        Sample time [s].
    z_next : ndarray, shape (n + 1,)
        Destination.
    """
    m = z.size  # n + 1
    e = f - z[0]
    w = 1.0
    for i in range(m):
        w *= omega
        if i < m - 2:
            rhs = z[i + 1]
        elif i == m - 2:
            rhs = z[i + 1] + drive
        else:
            rhs = 0.0
        z_next[i] = z[i] + tau * (rhs + gains[i] * w * e)


@njit(**_JIT)
def euler_rate(z, z_next, T, dz):
    """``dz = (z_next - z) / T``: the rate that makes the engine's Euler step land on
    ``z_next``."""
    for i in range(z.size):
        dz[i] = (z_next[i] - z[i]) / T


def binomial_gains(m: int) -> np.ndarray:
    """``C(m, 1), ..., C(m, m)``: the coefficients of ``(s + 1)^m`` after the leading one.

    Examples
    --------
    >>> binomial_gains(3)
    array([3., 3., 1.])
    """
    return np.array([float(math.comb(m, i)) for i in range(1, m + 1)])


@njit(**_JIT)
def _run(kind, samples, tau, z0, gain, vector, out):
    m = z0.size
    z = z0.copy()
    z_next = np.empty(m)
    for k in range(samples.size):
        for i in range(m):
            out[k, i] = z[i]
        if kind == KIND_LEVANT:
            levant_step(z, samples[k], 0.0, gain, vector, tau, z_next)
        elif kind == KIND_HGO:
            hgo_step(z, samples[k], 0.0, gain, vector, tau, z_next)
        else:
            eso_step(z, samples[k], 0.0, gain, vector, tau, z_next)
        for i in range(m):
            z[i] = z_next[i]


def run_on_signal(
    kind: str,
    samples,
    tau: float,
    *,
    order: int,
    L: float = 1.0,
    eps: float = 0.1,
    omega: float = 10.0,
    z0=None,
) -> np.ndarray:
    """Run an estimator over a sampled signal.

    Parameters
    ----------
    kind : {"differentiator", "hgo", "eso"}
        The estimator (:data:`KINDS`).
    samples : array_like
        The measured signal at ``t_k = k tau``.
    tau : float
        Sample time [s].
    order : int
        Highest derivative estimated, n (the ESO estimates up to ``f^(n-1)`` and the
        disturbance ``f^(n)``, with no model: ``drive = 0``).
    L, eps, omega : float
        Levant's bound, the HGO's e [s], the ESO's bandwidth [rad/s].
    z0 : array_like, optional
        Initial estimates (default: ``samples[0]`` and zero derivatives).

    Returns
    -------
    ndarray, shape (len(samples), order + 1)
        Row k: the estimates used at sample k (before it is processed).

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 5, 1e-3)
    >>> z = run_on_signal("differentiator", np.sin(t), 1e-3, order=2, L=2.0)
    >>> bool(abs(z[-1, 1] - np.cos(t[-1])) < 1e-2)
    True
    """
    if kind not in KINDS:
        raise ValueError(f"kind must be one of {tuple(KINDS)}, not {kind!r}")
    samples = np.ascontiguousarray(samples, dtype=float)
    m = order + 1
    start = np.zeros(m)
    start[0] = samples[0]
    if z0 is not None:
        start = np.array(z0, dtype=float)
    if kind == "differentiator":
        gain, vector = float(L), np.array(LEVANT_LAMBDAS[order])
    elif kind == "hgo":
        gain, vector = float(eps), binomial_gains(m)
    else:
        gain, vector = float(omega), binomial_gains(m)
    out = np.empty((samples.size, m))
    _run(KINDS[kind], samples, float(tau), start, gain, vector, out)
    return out
