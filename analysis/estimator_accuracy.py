"""Accuracy of the derivative estimators against the noise level, on a signal of known derivatives.

The test signal is ``f(t) = sin(t) + 0.5 sin(2.3 t)`` (so ``|f'''| <= 1 + 0.5 * 2.3^3 = 7.08``),
sampled at ``tau`` with additive noise uniform in ``[-eps, eps]`` (seeded). Each estimator
(:mod:`fahvctl.sim.estimators`) estimates ``f'`` and ``f''``; its error is the largest
``|z_i - f^(i)|`` after the transient (the second half of the run). The part due to the noise
is that error minus the noise-free one (the floor set by the sampling, or by a linear
observer's finite bandwidth); the slopes are fitted to it. The theory
(docs/sensors.md s3):

- Levant's differentiator of order n: ``O(eps^((n + 1 - i)/(n + 1)))`` on ``f^(i)`` with noise,
  i.e. slopes 2/3 and 1/3 on log-log axes for n = 2;
- a linear observer (HGO, ESO) at a fixed bandwidth: error linear in eps once the noise
  dominates (slope 1), above a floor set by its bandwidth.

:func:`accuracy_sweep` measures the errors; :func:`loglog_slope` fits the slope over the
largest noise levels. ``fahvctl study estimators`` writes the figure.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from fahvctl.sim.estimators import run_on_signal

__all__ = ["ESTIMATORS", "AccuracySweep", "accuracy_sweep", "loglog_slope", "test_signal"]

ESTIMATORS = {
    "differentiator": {"order": 2, "L": 8.0},  # L >= max |f'''| = 7.08, with margin
    "hgo": {"order": 2, "eps": 0.05},  # 1/e = 20 rad/s
    "eso": {"order": 3, "omega": 20.0},  # same order of bandwidth; the disturbance is f'''
}
"""The estimators compared and their tuning for the test signal (no model: ``drive = 0``)."""


def test_signal(t: np.ndarray) -> np.ndarray:
    """``(f, f', f'')`` of the test signal at times ``t`` [s], shape ``(3, len(t))``."""
    t = np.asarray(t, dtype=float)
    return np.array(
        [
            np.sin(t) + 0.5 * np.sin(2.3 * t),
            np.cos(t) + 0.5 * 2.3 * np.cos(2.3 * t),
            -np.sin(t) - 0.5 * 2.3**2 * np.sin(2.3 * t),
        ]
    )


test_signal.__test__ = False  # not a pytest test


@dataclasses.dataclass(frozen=True, kw_only=True)
class AccuracySweep:
    """Estimator errors over noise levels.

    Attributes
    ----------
    noise : ndarray
        Noise amplitudes eps [signal units].
    errors : dict of str to ndarray
        Per estimator, shape ``(len(noise), 2)``: the largest error on f' and on f'' after
        the transient.
    floor : dict of str to ndarray
        Per estimator, the same two errors without noise.
    tau : float
        Sample time [s].
    duration : float
        Run length [s].
    seed : int
        Noise seed.
    """

    noise: np.ndarray
    errors: dict
    tau: float
    duration: float
    seed: int

    floor: dict = dataclasses.field(default_factory=dict)

    def slope(self, estimator: str, derivative: int, top: int = 4) -> float:
        """:func:`loglog_slope` of the noise-induced part of ``estimator``'s error on
        ``f^(derivative)`` (the error minus the noise-free :attr:`floor`)."""
        excess = self.errors[estimator][:, derivative - 1] - self.floor[estimator][derivative - 1]
        return loglog_slope(self.noise, excess, top)

    def as_dict(self) -> dict:
        """JSON-ready description, slopes included."""
        return {
            "signal": "sin(t) + 0.5 sin(2.3 t)",
            "noise": "uniform in [-eps, eps]",
            "tau_s": self.tau,
            "duration_s": self.duration,
            "seed": self.seed,
            "tuning": ESTIMATORS,
            "noise_levels": self.noise.tolist(),
            "errors": {k: v.tolist() for k, v in self.errors.items()},
            "noise_free_errors": {k: v.tolist() for k, v in self.floor.items()},
            "slopes": {k: {f"d{i}": self.slope(k, i) for i in (1, 2)} for k in self.errors},
        }


def accuracy_sweep(
    noise_levels=(1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1),
    *,
    tau: float = 1e-3,
    duration: float = 20.0,
    seed: int = 0,
) -> AccuracySweep:
    """Measure each estimator's error against the noise amplitude.

    Parameters
    ----------
    noise_levels : sequence of float
        Noise amplitudes eps (>= 0).
    tau : float, optional
        Sample time [s].
    duration : float, optional
        Run length [s]; errors are taken over its second half.
    seed : int, optional
        Seed of the noise (the same noise sequence, scaled, at every level).

    Returns
    -------
    AccuracySweep
    """
    t = np.arange(0.0, duration, tau)
    truth = test_signal(t)
    unit = np.random.default_rng(seed).uniform(-1.0, 1.0, t.size)
    late = t >= duration / 2
    noise = np.asarray(noise_levels, dtype=float)
    if noise.size < 2 or not np.all(noise > 0):
        raise ValueError("noise_levels must hold at least two positive amplitudes")
    errors, floor = {}, {}
    for name, tuning in ESTIMATORS.items():
        rows = []
        for eps in (0.0, *noise):
            z = run_on_signal(name, truth[0] + eps * unit, tau, **tuning)
            rows.append([np.abs(z[late, i] - truth[i, late]).max() for i in (1, 2)])
        floor[name] = np.array(rows[0])
        errors[name] = np.array(rows[1:])
    return AccuracySweep(
        noise=noise, errors=errors, floor=floor, tau=tau, duration=duration, seed=seed
    )


def loglog_slope(noise, errors, top: int = 4) -> float:
    """Least-squares slope of ``log(errors)`` against ``log(noise)`` over the ``top`` largest
    noise levels (where the noise, not the sampling or the bandwidth, sets the error)."""
    noise = np.asarray(noise, dtype=float)
    errors = np.asarray(errors, dtype=float)
    order = np.argsort(noise)[-top:]
    return float(np.polyfit(np.log(noise[order]), np.log(errors[order]), 1)[0])
