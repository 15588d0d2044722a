"""Requirements on a campaign's metrics: which completed runs also flew *well enough*.

A run's status says only whether it reached its horizon. A run that completes with a 400 ft/s
velocity miss has not succeeded in any sense a designer means, so the report can judge each
run against requirements stated on its metrics, such as ``|V_tracking.final_error| <= 10``::

    fahvctl campaign report DIR --require "|V_tracking.final_error|<=10" \\
        --require "|h_tracking.final_error|<=10"

A run *meets* the requirements when its status is ``"ok"`` and every required metric is finite
and within its limit; a missing or non-finite value fails (it is never taken as a pass). The
rate of runs that meet them carries the same exact (Clopper-Pearson) interval as the
completion rate (:func:`fahvctl.campaigns.analysis.clopper_pearson`). Requirements are applied
when the report is written, not stored with the runs: the same store can be judged against
several sets of requirements.
"""

from __future__ import annotations

import dataclasses
import math
import re
from collections.abc import Mapping, Sequence

import numpy as np

from fahvctl.campaigns import analysis
from fahvctl.errors import InputError

__all__ = ["Requirement", "RequirementStats", "parse_requirement", "requirement_stats"]

_FORM = re.compile(r"^\s*(\|?)\s*([A-Za-z_][\w.\-]*)\s*(\|?)\s*(<=|>=)\s*(\S+)\s*$")


@dataclasses.dataclass(frozen=True)
class Requirement:
    """One bound on one metric.

    Attributes
    ----------
    metric : str
        Metric name (without the ``metric.`` prefix), e.g. ``"V_tracking.final_error"``.
    limit : float
        The bound, in the metric's own units (ft/s, ft, rad, ...).
    upper : bool
        ``True`` for ``<= limit``, ``False`` for ``>= limit``.
    absolute : bool
        Bound the magnitude ``|metric|`` rather than the signed value.
    """

    metric: str
    limit: float
    upper: bool = True
    absolute: bool = False

    def text(self) -> str:
        """The requirement as it is written on the command line."""
        name = f"|{self.metric}|" if self.absolute else self.metric
        return f"{name} {'<=' if self.upper else '>='} {self.limit:g}"

    def holds(self, values: np.ndarray) -> np.ndarray:
        """Element-wise: the values meet the bound (non-finite values do not)."""
        x = np.asarray(values, dtype=float)
        if self.absolute:
            x = np.abs(x)
        with np.errstate(invalid="ignore"):
            ok = x <= self.limit if self.upper else x >= self.limit
        return ok & np.isfinite(x)


def parse_requirement(text: str) -> Requirement:
    """Read ``METRIC<=LIMIT``, ``METRIC>=LIMIT`` or ``|METRIC|<=LIMIT``.

    Parameters
    ----------
    text : str
        The requirement.

    Returns
    -------
    Requirement

    Raises
    ------
    InputError
        When the text has none of those forms or the limit is not a finite number.

    Examples
    --------
    >>> parse_requirement("|V_tracking.final_error|<=10").text()
    '|V_tracking.final_error| <= 10'
    """
    m = _FORM.match(str(text))
    if m is None or (m.group(1) != m.group(3)):
        raise InputError(
            f"--require {text!r}: expected METRIC<=LIMIT, METRIC>=LIMIT or |METRIC|<=LIMIT "
            "(for example '|V_tracking.final_error|<=10')"
        )
    try:
        limit = float(m.group(5))
    except ValueError:
        limit = math.nan
    if not math.isfinite(limit):
        raise InputError(f"--require {text!r}: the limit {m.group(5)!r} is not a finite number")
    return Requirement(
        metric=m.group(2), limit=limit, upper=m.group(4) == "<=", absolute=m.group(1) == "|"
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class RequirementStats:
    """How many runs of one controller on one scenario meet the requirements.

    Attributes
    ----------
    controller, scenario : str
    n : int
        Runs recorded.
    completed : int
        Runs with status ``"ok"``.
    met : int
        Completed runs that meet every requirement.
    rate : float
        ``met / n``.
    ci : tuple of float
        Exact (Clopper-Pearson) interval of ``rate`` at ``confidence``.
    confidence : float
    failed_by : dict
        ``{requirement text: completed runs that fail it}`` (a run can fail several).
    """

    controller: str
    scenario: str
    n: int
    completed: int
    met: int
    rate: float
    ci: tuple[float, float]
    confidence: float
    failed_by: Mapping[str, int]


def requirement_stats(
    table, requirements: Sequence[Requirement], *, confidence: float = 0.95
) -> list[RequirementStats]:
    """Judge every run against the requirements, per controller and scenario.

    Parameters
    ----------
    table : RunTable
    requirements : sequence of Requirement
        At least one.
    confidence : float, optional
        Confidence level of the intervals. Default 0.95.

    Returns
    -------
    list of RequirementStats
        One per ``(controller, scenario)``, in the order of
        :func:`fahvctl.campaigns.analysis.groups`.

    Raises
    ------
    InputError
        When a requirement names a metric the campaign does not record.
    """
    if not requirements:
        raise ValueError("requirement_stats needs at least one requirement")
    names = analysis.metric_names(table)
    for r in requirements:
        if r.metric not in names:
            raise InputError(
                f"--require {r.text()!r}: {r.metric!r} is not a metric of this campaign "
                f"(allowed: {', '.join(names) or 'none'})"
            )
    status = np.asarray(table.columns["status"]).astype(str)
    ok = status == analysis.SUCCESS
    passes = {r.text(): r.holds(table.columns[f"metric.{r.metric}"]) for r in requirements}
    controllers = np.asarray(table.columns["controller"]).astype(str)
    scenarios = np.asarray(table.columns["scenario"]).astype(str)
    out = []
    for controller, scenario in analysis.groups(table):
        m = (controllers == controller) & (scenarios == scenario)
        done = m & ok
        met = done.copy()
        failed_by = {}
        for text, good in passes.items():
            failed_by[text] = int((done & ~good).sum())
            met &= good
        n, k = int(m.sum()), int(met.sum())
        out.append(
            RequirementStats(
                controller=controller,
                scenario=scenario,
                n=n,
                completed=int(done.sum()),
                met=k,
                rate=k / n,
                ci=analysis.clopper_pearson(k, n, confidence),
                confidence=confidence,
                failed_by=failed_by,
            )
        )
    return out
