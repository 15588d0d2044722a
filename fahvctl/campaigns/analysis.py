"""Statistics of a campaign's run table: success rates, metric percentiles, worst runs.

Reads a :class:`fahvctl.campaigns.store.RunTable` (any object with ``columns`` and ``meta``
mappings in its layout: ``run_id``, ``controller``, ``scenario``, ``seed``, ``status``,
``reason``, ``t_fail``, ``wall_s``, ``input.<name>``, ``metric.<name>``) and never simulates.

A run *succeeds* when its status is ``"ok"`` (it reached the horizon); ``"diverged"`` and
``"error"`` runs are failures and are counted, never dropped. The success rate of a group of
``n`` runs with ``k`` successes carries the exact (Clopper-Pearson) interval

    lower = B^-1(a/2; k, n - k + 1),   upper = B^-1(1 - a/2; k + 1, n - k)

with ``B^-1`` the inverse regularized incomplete beta function (``lower = 0`` when ``k = 0``,
``upper = 1`` when ``k = n``): the interval covers the true rate with probability at least
``1 - a`` for every rate, at the price of being conservative (docs/campaign-analysis.md s1).
"""

from __future__ import annotations

import dataclasses
import json
import math
import shlex
from collections.abc import Mapping

import numpy as np

__all__ = [
    "SUCCESS",
    "ChoiceStats",
    "choice_breakdown",
    "choice_inputs",
    "GroupStats",
    "MetricSummary",
    "WorstRun",
    "clopper_pearson",
    "group_stats",
    "groups",
    "input_names",
    "key_metric",
    "metric_names",
    "reproduce_command",
    "spec_of",
    "worst_runs",
]

SUCCESS = "ok"
"""The run status that counts as a success."""

PERCENTILES = (5.0, 50.0, 95.0)
"""Percentiles reported for each metric [%]."""


def clopper_pearson(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """Exact (Clopper-Pearson) confidence interval of a binomial proportion.

    Parameters
    ----------
    successes : int
        Number of successes ``k``, in ``[0, n]``.
    n : int
        Number of trials, ``>= 1``.
    confidence : float, optional
        Confidence level in (0, 1). Default 0.95.

    Returns
    -------
    tuple of float
        ``(lower, upper)`` bounds of the success probability.

    Raises
    ------
    ValueError
        For ``n < 1``, ``k`` outside ``[0, n]`` or a confidence outside (0, 1).

    Examples
    --------
    >>> lo, hi = clopper_pearson(0, 10)
    >>> lo, round(hi, 4)
    (0.0, 0.3085)
    """
    from scipy.special import betaincinv

    k, n = int(successes), int(n)
    if n < 1 or not 0 <= k <= n:
        raise ValueError(f"need 0 <= successes <= n and n >= 1, got {k} of {n}")
    if not 0.0 < confidence < 1.0:
        raise ValueError(f"confidence must lie in (0, 1), got {confidence}")
    a = 1.0 - confidence
    lower = 0.0 if k == 0 else float(betaincinv(k, n - k + 1, a / 2.0))
    upper = 1.0 if k == n else float(betaincinv(k + 1, n - k, 1.0 - a / 2.0))
    return lower, upper


def spec_of(table) -> dict:
    """The campaign file's tables (``campaign``, ``conditions``, ``dispersion``, ``keep``) as
    recorded in the table's ``meta["spec_json"]`` (``{}`` if absent or unreadable)."""
    text = table.meta.get("spec_json") if table.meta else None
    if not text:
        return {}
    try:
        spec = json.loads(text)
    except ValueError:
        return {}
    if isinstance(spec, dict) and isinstance(spec.get("file"), dict):
        spec = spec["file"]  # the campaign's canonical JSON: the parsed file under "file"
    return spec if isinstance(spec, dict) else {}


def metric_names(table) -> list[str]:
    """Names of the metric columns (without the ``metric.`` prefix), in table order."""
    return [k[len("metric.") :] for k in table.columns if k.startswith("metric.")]


def input_names(table, *, varying: bool = False) -> list[str]:
    """Names of the input columns (without ``input.``); ``varying``: only those that vary."""
    out = []
    for k, col in table.columns.items():
        if not k.startswith("input."):
            continue
        if varying:
            x = np.asarray(col, dtype=float)
            x = x[np.isfinite(x)]
            if x.size == 0 or np.all(x == x[0]):
                continue
        out.append(k[len("input.") :])
    return out


def key_metric(table, preferred: str | None = None) -> str | None:
    """The metric a report ranks by: ``preferred``, else the spec's ``[keep] metric``, else
    the first metric column (``None`` when the table has no metric)."""
    names = metric_names(table)
    for name in (preferred, spec_of(table).get("keep", {}).get("metric")):
        if name and name in names:
            return name
    return names[0] if names else None


@dataclasses.dataclass(frozen=True, kw_only=True)
class MetricSummary:
    """Percentiles of one metric over a group's completed runs.

    Attributes
    ----------
    name : str
    finite : int
        Completed runs with a finite value.
    percentiles : dict
        ``{percent: value}`` for ``PERCENTILES`` (NaN without finite values).
    worst : float
        Largest finite value (NaN without one).
    """

    name: str
    finite: int
    percentiles: Mapping[float, float]
    worst: float


@dataclasses.dataclass(frozen=True, kw_only=True)
class GroupStats:
    """Statistics of the runs of one controller on one scenario.

    Attributes
    ----------
    controller, scenario : str
    n : int
        Runs recorded.
    successes : int
        Runs with status ``"ok"``.
    status_counts : dict
        ``{status: count}``.
    rate : float
        ``successes / n``.
    ci : tuple of float
        Exact (Clopper-Pearson) interval of the rate at ``confidence``.
    confidence : float
    metrics : tuple of MetricSummary
        Over the completed runs only (a diverged run's metrics cover a shorter span).
    """

    controller: str
    scenario: str
    n: int
    successes: int
    status_counts: Mapping[str, int]
    rate: float
    ci: tuple[float, float]
    confidence: float
    metrics: tuple[MetricSummary, ...]


def _mask(table, controller=None, scenario=None) -> np.ndarray:
    c = table.columns
    m = np.ones(len(c["run_id"]), dtype=bool)
    if controller is not None:
        m &= np.asarray(c["controller"]) == controller
    if scenario is not None:
        m &= np.asarray(c["scenario"]) == scenario
    return m


def groups(table) -> list[tuple[str, str]]:
    """The ``(controller, scenario)`` pairs present, in order of first appearance."""
    seen: dict = {}
    for pair in zip(table.columns["controller"], table.columns["scenario"], strict=True):
        seen.setdefault((str(pair[0]), str(pair[1])), None)
    return list(seen)


def group_stats(table, *, confidence: float = 0.95) -> list[GroupStats]:
    """Success rate with its exact interval and metric percentiles per controller and scenario.

    Parameters
    ----------
    table : RunTable
    confidence : float, optional
        Confidence level of the intervals. Default 0.95.

    Returns
    -------
    list of GroupStats
        One per ``(controller, scenario)``, in order of first appearance.
    """
    status = np.asarray(table.columns["status"]).astype(str)
    out = []
    for controller, scenario in groups(table):
        m = _mask(table, controller, scenario)
        st = status[m]
        n = int(m.sum())
        ok = st == SUCCESS
        k = int(ok.sum())
        summaries = []
        for name in metric_names(table):
            x = np.asarray(table.columns[f"metric.{name}"], dtype=float)[m][ok]
            x = x[np.isfinite(x)]
            pct = (
                {
                    p: float(v)
                    for p, v in zip(PERCENTILES, np.percentile(x, PERCENTILES), strict=True)
                }
                if x.size
                else dict.fromkeys(PERCENTILES, math.nan)
            )
            summaries.append(
                MetricSummary(
                    name=name,
                    finite=int(x.size),
                    percentiles=pct,
                    worst=float(x.max()) if x.size else math.nan,
                )
            )
        values, counts = np.unique(st, return_counts=True)
        out.append(
            GroupStats(
                controller=controller,
                scenario=scenario,
                n=n,
                successes=k,
                status_counts={str(v): int(c) for v, c in zip(values, counts, strict=True)},
                rate=k / n,
                ci=clopper_pearson(k, n, confidence),
                confidence=confidence,
                metrics=tuple(summaries),
            )
        )
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class WorstRun:
    """One of the worst runs, with the command that reproduces it.

    Attributes
    ----------
    run_id : int
    controller, scenario, status, reason : str
    t_fail : float
        Divergence time [s] (NaN for a completed run).
    metric : str
        The ranking metric.
    value : float
        Its value in this run.
    inputs : dict
        The run's sampled inputs.
    command : str
        ``fahvctl campaign show DIR RUN_ID``.
    """

    run_id: int
    controller: str
    scenario: str
    status: str
    reason: str
    t_fail: float
    metric: str
    value: float
    inputs: Mapping[str, float]
    command: str


def reproduce_command(directory, run_id: int) -> str:
    """The shell command that reproduces one run: ``fahvctl campaign show DIR RUN_ID``."""
    return f"fahvctl campaign show {shlex.quote(str(directory))} {int(run_id)}"


def worst_runs(
    table,
    directory,
    *,
    metric: str | None = None,
    count: int = 10,
    controller: str | None = None,
    scenario: str | None = None,
) -> list[WorstRun]:
    """The ``count`` worst runs: failures first (earliest failure first), then the completed
    runs by decreasing ``metric`` (NaN last).

    Parameters
    ----------
    table : RunTable
    directory : str or Path
        The campaign folder, for the reproducing command.
    metric : str, optional
        Ranking metric (default: :func:`key_metric`).
    count : int, optional
        How many. Default 10.
    controller, scenario : str, optional
        Restrict to one controller and/or scenario.

    Returns
    -------
    list of WorstRun
    """
    c = table.columns
    metric = key_metric(table, metric)
    m = np.flatnonzero(_mask(table, controller, scenario))
    status = np.asarray(c["status"]).astype(str)
    t_fail = np.asarray(c["t_fail"], dtype=float)
    values = (
        np.asarray(c[f"metric.{metric}"], dtype=float)
        if metric is not None
        else np.full(len(c["run_id"]), math.nan)
    )

    def rank(i):
        if status[i] != SUCCESS:
            t = t_fail[i] if math.isfinite(t_fail[i]) else -math.inf
            return (0, t, 0.0)
        v = values[i]
        return (1, 0.0, -v if math.isfinite(v) else math.inf)

    order = sorted(m, key=lambda i: (rank(i), int(c["run_id"][i])))[: max(int(count), 0)]
    names = input_names(table)
    out = []
    for i in order:
        run_id = int(c["run_id"][i])
        out.append(
            WorstRun(
                run_id=run_id,
                controller=str(c["controller"][i]),
                scenario=str(c["scenario"][i]),
                status=str(status[i]),
                reason=str(c["reason"][i] or ""),
                t_fail=float(t_fail[i]),
                metric=metric or "",
                value=float(values[i]),
                inputs={n: float(c[f"input.{n}"][i]) for n in names},
                command=reproduce_command(directory, run_id),
            )
        )
    return out


def choice_inputs(table) -> dict[str, tuple]:
    """``{input: values}`` of the spec's ``choice`` dispersions (the stored input is the index
    of the drawn value)."""
    out = {}
    for entry in spec_of(table).get("dispersion", []) or []:
        if isinstance(entry, dict) and entry.get("distribution") == "choice":
            name, values = entry.get("name"), entry.get("values")
            if name and isinstance(values, list) and f"input.{name}" in table.columns:
                out[str(name)] = tuple(values)
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class ChoiceStats:
    """Success of one controller over the runs that drew one combination of choices.

    Attributes
    ----------
    controller : str
    choices : dict
        ``{input: drawn value}``.
    n, successes : int
    rate : float
    ci : tuple of float
        Exact 95 % interval.
    """

    controller: str
    choices: Mapping[str, object]
    n: int
    successes: int
    rate: float
    ci: tuple[float, float]


def choice_breakdown(table, names: list[str] | None = None) -> list[ChoiceStats]:
    """Success rate per controller and per combination of the drawn ``choice`` values.

    Parameters
    ----------
    table : RunTable
    names : list of str, optional
        Choice inputs to combine (default: every choice input of the spec).

    Returns
    -------
    list of ChoiceStats
        Only the combinations that occur, in the order of the values in the spec.
    """
    choices = choice_inputs(table)
    names = list(choices if names is None else names)
    if not names:
        return []
    c = table.columns
    ok = np.asarray(c["status"]).astype(str) == SUCCESS
    ctrl = np.asarray(c["controller"]).astype(str)
    idx = np.column_stack([np.asarray(c[f"input.{n}"], dtype=float) for n in names])
    out = []
    for name in dict.fromkeys(ctrl):
        mine = ctrl == name
        combos = sorted(
            {tuple(int(v) for v in row) for row in idx[mine] if np.isfinite(row).all()}
        )
        for combo in combos:
            m = mine & np.all(idx == np.array(combo, dtype=float), axis=1)
            n, k = int(m.sum()), int((m & ok).sum())
            out.append(
                ChoiceStats(
                    controller=name,
                    choices={nm: choices[nm][j] for nm, j in zip(names, combo, strict=True)},
                    n=n,
                    successes=k,
                    rate=k / n,
                    ci=clopper_pearson(k, n),
                )
            )
    return out
