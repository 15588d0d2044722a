"""Envelope views of a campaign: results per flight condition, and certification of the
linear designs at each grid point.

:func:`envelope_cells` aggregates the run table per flight condition (the ``input.V_ft_s`` and
``input.h_ft`` columns): the success rate and the median of one metric, per controller.
:func:`certify_point` runs, at one trim, the checks a designer would run before trusting a
point design there:

- the validator's trim checks (:func:`fahvctl.analysis.trim_checks.trim_checks`: residual,
  inputs and alpha within limits, det B and cond B of the design model's input matrix) and
  the parameter set's trusted V/h limits;
- the closed-loop eigenvalues of the LQR (:mod:`fahvctl.designs.lqr`) designed at that trim,
  on its 15-state augmented linearization;
- the LMI robust design (:mod:`fahvctl.designs.lmi`) solved around that trim: the closed-loop
  eigenvalues at the nominal vertex (all 13 plant states and both integrators) and the
  margin of its decay certificate, that is the worst vertex LMI eigenvalue (must be below 0)
  and the decay margin ``-(alpha + max Re lambda)`` of the worst reduced closed loop (must be
  above 0).
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping

import numpy as np

from fahvctl.campaigns.analysis import SUCCESS, key_metric

__all__ = [
    "V_COLUMN",
    "H_COLUMN",
    "Cell",
    "Certification",
    "certify_grid",
    "certify_point",
    "envelope_cells",
    "grid_points",
]

V_COLUMN = "input.V_ft_s"
"""Run-table column of the flight condition's airspeed [ft/s]."""
H_COLUMN = "input.h_ft"
"""Run-table column of the flight condition's altitude [ft]."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Cell:
    """Runs of one controller at one flight condition.

    Attributes
    ----------
    controller : str
    velocity, altitude : float
        Flight condition [ft/s, ft].
    n, successes : int
    rate : float
    metric : str
    median : float
        Median of ``metric`` over the completed runs (NaN without one).
    """

    controller: str
    velocity: float
    altitude: float
    n: int
    successes: int
    rate: float
    metric: str
    median: float


def grid_points(table) -> list[tuple[float, float]]:
    """The distinct ``(V, h)`` flight conditions of the table, sorted (empty without them)."""
    c = table.columns
    if V_COLUMN not in c or H_COLUMN not in c:
        return []
    V = np.asarray(c[V_COLUMN], dtype=float)
    h = np.asarray(c[H_COLUMN], dtype=float)
    return sorted({(float(v), float(a)) for v, a in zip(V, h, strict=True)})


def envelope_cells(table, *, metric: str | None = None) -> list[Cell]:
    """Success rate and median ``metric`` per controller and flight condition.

    Parameters
    ----------
    table : RunTable
    metric : str, optional
        Default :func:`fahvctl.campaigns.analysis.key_metric`.

    Returns
    -------
    list of Cell
        Empty when the table has no flight-condition columns.
    """
    c = table.columns
    if V_COLUMN not in c or H_COLUMN not in c:
        return []
    metric = key_metric(table, metric)
    V = np.asarray(c[V_COLUMN], dtype=float)
    h = np.asarray(c[H_COLUMN], dtype=float)
    ok = np.asarray(c["status"]).astype(str) == SUCCESS
    y = np.asarray(c[f"metric.{metric}"], dtype=float) if metric else np.full(V.size, math.nan)
    ctrl = np.asarray(c["controller"]).astype(str)
    out = []
    for name in dict.fromkeys(ctrl):
        for v, a in grid_points(table):
            m = (ctrl == name) & (V == v) & (h == a)
            n = int(m.sum())
            if n == 0:
                continue
            k = int((m & ok).sum())
            vals = y[m & ok]
            vals = vals[np.isfinite(vals)]
            out.append(
                Cell(
                    controller=name,
                    velocity=v,
                    altitude=a,
                    n=n,
                    successes=k,
                    rate=k / n,
                    metric=metric or "",
                    median=float(np.median(vals)) if vals.size else math.nan,
                )
            )
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class Certification:
    """Checks and linear designs at one trim.

    Attributes
    ----------
    velocity, altitude : float
        Flight condition [ft/s, ft].
    parameters : str
        Parameter set name.
    trim_success : bool
    checks : tuple of dict
        The trim checks (``name``, ``passed``, ``value``, ``message``).
    alpha_deg : float
        Trim angle of attack [deg] (reports only).
    det_B, cond_B : float
        Of the design model's input matrix at the trim (NaN when the trim failed).
    lqr_poles : ndarray
        Closed-loop eigenvalues of the LQR at the trim [1/s] (empty when not designed).
    lqr_max_real : float
    lmi_success : bool
        The LMI certificate holds at all its vertices.
    lmi_message : str
    lmi_poles : ndarray
        Closed-loop eigenvalues of the LMI design at the nominal vertex, full state [1/s].
    lmi_max_real : float
        Largest real part of ``lmi_poles`` [1/s].
    lmi_worst_eigenvalue : float
        Worst vertex LMI eigenvalue (scaled units; certified when < 0).
    lmi_decay_margin : float
        ``-(alpha + worst reduced closed-loop Re)`` [1/s]; the decay rate holds when > 0.
    passed : bool
        Every trim check passed, the LQR is stable and the LMI certificate holds.
    """

    velocity: float
    altitude: float
    parameters: str
    trim_success: bool
    checks: tuple[Mapping, ...]
    alpha_deg: float
    det_B: float
    cond_B: float
    lqr_poles: np.ndarray
    lqr_max_real: float
    lmi_success: bool
    lmi_message: str
    lmi_poles: np.ndarray
    lmi_max_real: float
    lmi_worst_eigenvalue: float
    lmi_decay_margin: float
    passed: bool


def _limits_check(velocity, altitude, params) -> dict:
    lo_v, hi_v, lo_h, hi_h = (params[k] for k in ("V_min", "V_max", "h_min", "h_max"))
    ok = bool(lo_v <= velocity <= hi_v and lo_h <= altitude <= hi_h)
    return {
        "name": "condition.within_model_limits",
        "passed": ok,
        "value": [velocity, altitude],
        "message": f"V = {velocity:g} ft/s, h = {altitude:g} ft "
        + ("inside" if ok else "OUTSIDE")
        + f" V in [{lo_v:g}, {hi_v:g}] ft/s, h in [{lo_h:g}, {hi_h:g}] ft ({params.name})",
    }


def certify_point(
    velocity: float,
    altitude: float,
    params="flexible",
    *,
    gamma: float = 0.0,
    lqr_design="lqr",
    lmi_design="lmi",
) -> Certification:
    """Trim checks and the LQR and LMI closed loops at one flight condition.

    Parameters
    ----------
    velocity, altitude : float
        Flight condition [ft/s, ft].
    params : str or VehicleParameters, optional
        Parameter set (default ``"flexible"``).
    gamma : float, optional
        Flight-path angle of the trim [rad]. Default 0.
    lqr_design, lmi_design : str or Path or None, optional
        Design files; ``None`` skips that design.

    Returns
    -------
    Certification
        Never raises for a point that does not trim or a design that fails: the result says so.

    Examples
    --------
    >>> cert = certify_point(7710.0, 85000.0, lmi_design=None)
    >>> cert.trim_success, cert.lqr_max_real < 0
    (True, True)
    """
    from fahvctl.analysis.trim_checks import trim_checks
    from fahvctl.errors import FahvctlError
    from fahvctl.model import iolin
    from fahvctl.model.parameters import load_parameters
    from fahvctl.model.trim import trim

    params = load_parameters(params) if isinstance(params, str) else params
    checks = [_limits_check(velocity, altitude, params)]
    tp = trim(velocity, altitude, gamma, params)
    for c in trim_checks(tp):
        checks.append(
            {"name": c.name, "passed": bool(c.passed), "value": c.value, "message": c.message}
        )
    io = iolin.evaluate(tp.states, params)  # the B the trim check judged
    det_B, cond_B = float(io.det_B), float(io.cond_B)
    empty = np.zeros(0, dtype=complex)
    lqr_poles, lqr_max = empty, math.nan
    lmi_ok, lmi_msg, lmi_poles, lmi_max = False, "not designed", empty, math.nan
    lmi_eig = lmi_margin = math.nan
    if tp.success and lqr_design is not None:
        from fahvctl.designs.lqr import load_lqr_design, lqr_gain

        K, poles, A_aug, B_aug = lqr_gain(tp, load_lqr_design(lqr_design))
        lqr_poles = np.linalg.eigvals(A_aug - B_aug @ K)
        lqr_max = float(np.max(lqr_poles.real))
    if not tp.success:
        lmi_msg = f"no trim: {tp.message}"
    elif lmi_design is not None:
        from fahvctl.designs.lmi import load_lmi_design, solve_lmi

        try:
            with warnings.catch_warnings():  # "may be inaccurate": the status says it
                warnings.simplefilter("ignore", UserWarning)
                sol = solve_lmi(tp, load_lmi_design(lmi_design))
        except FahvctlError as exc:  # a vertex that does not trim
            lmi_msg = str(exc)
        else:
            lmi_ok, lmi_msg = bool(sol.success), sol.message
            v0 = sol.vertices[0]
            if np.all(np.isfinite(sol.gain)):
                lmi_poles = np.linalg.eigvals(v0.A_full - v0.B_full @ sol.gain)
                lmi_max = float(np.max(lmi_poles.real))
            lmi_eig = float(max(sol.lmi_max_eigenvalue))
            lmi_margin = float(-(sol.decay_rate + max(sol.closed_loop_max_real)))
    passed = (
        all(c["passed"] for c in checks)
        and (lqr_design is None or (math.isfinite(lqr_max) and lqr_max < 0))
        and (lmi_design is None or lmi_ok)
    )
    return Certification(
        velocity=float(velocity),
        altitude=float(altitude),
        parameters=params.name,
        trim_success=bool(tp.success),
        checks=tuple(checks),
        alpha_deg=math.degrees(float(tp.alpha)),
        det_B=det_B,
        cond_B=cond_B,
        lqr_poles=lqr_poles,
        lqr_max_real=lqr_max,
        lmi_success=lmi_ok,
        lmi_message=lmi_msg,
        lmi_poles=lmi_poles,
        lmi_max_real=lmi_max,
        lmi_worst_eigenvalue=lmi_eig,
        lmi_decay_margin=lmi_margin,
        passed=bool(passed),
    )


def certify_grid(points, params="flexible", *, progress: bool = False, **kw) -> list:
    """:func:`certify_point` at each ``(V, h)`` of ``points`` (tqdm on stderr if ``progress``)."""
    from fahvctl.model.parameters import load_parameters

    params = load_parameters(params) if isinstance(params, str) else params
    points = list(points)
    if progress:
        from tqdm import tqdm

        points = tqdm(points, desc="certify", unit="point", leave=False)
    return [certify_point(v, h, params, **kw) for v, h in points]
