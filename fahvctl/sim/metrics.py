"""Performance metrics: pure functions of a :class:`~fahvctl.sim.results.SimulationResult`.

Conventions (docs/comparison.md s3.1):

- tracking errors are ``e_V = V - V_d`` [ft/s] and ``e_h = h - h_d`` [ft] against the
  *filtered* reference the controller tracks;
- IAE, ISE, ITAE are trapezoidal integrals of ``|e|``, ``e^2`` and ``t |e|``;
- settling time and overshoot are those of the response to the *step command* (the final
  value of the reference), within a band of 2 % of the step unless stated;
- "peak error after settling" is the largest ``|e|`` once the reference itself has settled
  (entered and stayed in its 2 % band);
- control energy is ``int (u - u(0))^2 dt`` per channel (deviation from the initial trim), and
  the chattering index is the total variation of each applied input per second;
- post-fault peak error is the largest ``|e|`` after the fault time; recovery time is the
  time after the fault until ``|e|`` re-enters, and stays in, the given band;
- the effectiveness an adaptive gain implies is ``E = 1 / theta_hat`` (the seed's
  ``theta = 1/(1 - mu)`` with ``mu = 1 - E_min``).

Every function takes plain arrays or a result; none simulates.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "integral_errors",
    "settling_time",
    "overshoot_percent",
    "total_variation_rate",
    "control_energy",
    "recovery_time",
    "summarize",
]


def _trapz(y, t) -> float:
    y = np.asarray(y, dtype=float)
    t = np.asarray(t, dtype=float)
    if t.size < 2:
        return 0.0
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


def integral_errors(t, e) -> dict:
    """IAE, ISE and ITAE of an error history.

    Parameters
    ----------
    t : array_like
        Time [s].
    e : array_like
        Error [signal units].

    Returns
    -------
    dict
        ``{"IAE": .., "ISE": .., "ITAE": ..}`` [units s, units^2 s, units s^2].

    Examples
    --------
    >>> integral_errors([0.0, 1.0], [1.0, 1.0])["IAE"]
    1.0
    """
    t = np.asarray(t, dtype=float)
    e = np.asarray(e, dtype=float)
    return {
        "IAE": _trapz(np.abs(e), t),
        "ISE": _trapz(e * e, t),
        "ITAE": _trapz((t - t[0]) * np.abs(e), t) if t.size else 0.0,
    }


def _last_outside(t, deviation, band) -> float:
    outside = np.flatnonzero(np.abs(deviation) > band)
    if outside.size == 0:
        return float(t[0])
    k = outside[-1]
    if k + 1 >= len(t):
        return math.nan  # never settled within the record
    return float(t[k + 1])


def settling_time(t, y, target, band) -> float:
    """First time after which ``|y - target| <= band`` for the rest of the record.

    Returns
    -------
    float
        Time [s] (relative to the record's start time), ``nan`` if never settled.
    """
    t = np.asarray(t, dtype=float)
    ts = _last_outside(t, np.asarray(y, dtype=float) - target, band)
    return ts - float(t[0]) if math.isfinite(ts) else math.nan


def overshoot_percent(y, initial, target) -> float:
    """Overshoot of a step response past its target, in percent of the step (>= 0)."""
    y = np.asarray(y, dtype=float)
    step = target - initial
    if step == 0:
        return 0.0
    beyond = (y - target) * math.copysign(1.0, step)
    return float(max(0.0, beyond.max()) / abs(step) * 100.0)


def total_variation_rate(t, u) -> float:
    """Total variation of ``u`` per second: ``sum |du| / duration`` [units/s]."""
    t = np.asarray(t, dtype=float)
    u = np.asarray(u, dtype=float)
    if t.size < 2 or t[-1] == t[0]:
        return 0.0
    return float(np.sum(np.abs(np.diff(u))) / (t[-1] - t[0]))


def control_energy(t, u) -> float:
    """``int (u - u(0))^2 dt`` [units^2 s]."""
    u = np.asarray(u, dtype=float)
    if u.size == 0:
        return 0.0
    return _trapz((u - u[0]) ** 2, t)


def recovery_time(t, e, t_fault, band) -> float:
    """Seconds after ``t_fault`` until ``|e|`` re-enters and stays within ``band``.

    Returns 0 when the error never leaves the band after the fault, ``nan`` when it does
    not recover within the record.
    """
    t = np.asarray(t, dtype=float)
    mask = t >= t_fault
    if not mask.any():
        return math.nan
    ts = _last_outside(t[mask], np.asarray(e, dtype=float)[mask], band)
    return ts - float(t_fault) if math.isfinite(ts) else math.nan


def summarize(
    result,
    *,
    t_fault: float | None = None,
    true_effectiveness: float | None = None,
    error_bands: tuple[float, float] = (1.0, 10.0),
    settle_fraction: float = 0.02,
) -> dict:
    """Every metric of a run, JSON-ready.

    Parameters
    ----------
    result : SimulationResult
        A closed-loop run (it may have stopped early; metrics cover what was recorded).
    t_fault : float, optional
        Fault onset [s], for the post-fault metrics.
    true_effectiveness : float, optional
        The true minimum effectiveness E_min, reported beside the one theta_hat implies.
    error_bands : tuple of float, optional
        ``(V band [ft/s], h band [ft])`` for recovery times. Default (1 ft/s, 10 ft).
    settle_fraction : float, optional
        Settling band as a fraction of the commanded step. Default 0.02.

    Returns
    -------
    dict
    """
    t = np.asarray(result.time)
    out: dict = {
        "success": bool(result.success),
        "message": result.message,
        "duration_s": float(t[-1] - t[0]) if t.size else 0.0,
    }
    if t.size < 2:
        return out
    for key, sig, ref, band in (
        ("V", "V", "V_d", error_bands[0]),
        ("h", "h", "h_d", error_bands[1]),
    ):
        y = np.asarray(result[sig])
        r = np.asarray(result[ref])
        e = y - r
        m = integral_errors(t, e)
        initial, target = float(r[0]), float(r[-1])
        step = target - initial
        m["max_abs_error"] = float(np.max(np.abs(e)))
        m["final_error"] = float(e[-1])
        if step != 0:
            sband = settle_fraction * abs(step)
            m["settling_time_s"] = settling_time(t, y, target, sband)
            m["overshoot_percent"] = overshoot_percent(y, float(y[0]), target)
            t_ref = settling_time(t, r, target, sband)
            if math.isfinite(t_ref):
                after = t >= t[0] + t_ref
                m["reference_settling_time_s"] = t_ref
                m["peak_error_after_settling"] = float(np.max(np.abs(e[after])))
        if t_fault is not None and t[-1] >= t_fault:
            post = t >= t_fault
            m["post_fault_peak_error"] = float(np.max(np.abs(e[post])))
            m["recovery_band"] = band
            m["recovery_time_s"] = recovery_time(t, e, t_fault, band)
        out[f"{key}_tracking"] = m
    inputs = {}
    for name in result.applied_names:
        u = np.asarray(result[name])
        inputs[name] = {
            "control_energy": control_energy(t, u),
            "chattering_index_per_s": total_variation_rate(t, u),
            "min": float(u.min()),
            "max": float(u.max()),
            "saturated_time_s": float(result.saturated_time.get(name, 0.0)),
        }
    out["inputs"] = inputs
    states = {}
    for name in ("eta1", "eta2", "eta3"):
        states[f"peak_abs_{name}"] = float(np.max(np.abs(result[name])))
    alpha = np.asarray(result["alpha"])
    states["peak_abs_alpha_deg"] = math.degrees(float(np.max(np.abs(alpha))))
    states["peak_abs_alpha_change_deg"] = math.degrees(float(np.max(np.abs(alpha - alpha[0]))))
    out["states"] = states
    if "theta_hat" in result:
        th = float(np.asarray(result["theta_hat"])[-1])
        adaptive = {
            "theta_hat_final": th,
            "implied_effectiveness": (1.0 / th) if th > 0 else math.nan,
        }
        if true_effectiveness is not None:
            adaptive["true_effectiveness"] = float(true_effectiveness)
            adaptive["true_theta"] = 1.0 / float(true_effectiveness)
        if "v_hat" in result:
            adaptive["v_hat_final"] = float(np.asarray(result["v_hat"])[-1])
        out["adaptive"] = adaptive
    for name in ("s_V", "s_h"):
        if name in result:
            s = np.asarray(result[name])
            out.setdefault("sliding", {})[f"rms_{name}"] = float(np.sqrt(np.mean(s * s)))
            out["sliding"][f"max_abs_{name}"] = float(np.max(np.abs(s)))
    return out
