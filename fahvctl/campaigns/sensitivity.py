"""Sensitivity of a campaign's metrics to its dispersed inputs.

Two measures, both per controller and scenario:

- **Spearman rank correlation** ``rho`` of each metric (over the completed runs) and of the
  success flag (over every run) with each input that varies. It needs no particular sampling
  and detects any monotone dependence; it says nothing about interactions.
- **Sobol indices** (SALib): the first-order index ``S1`` (share of the metric's variance
  explained by the input alone) and the total index ``ST`` (with all its interactions). They
  need a Saltelli design (the campaign file's ``sampling = "saltelli"``): blocks of
  ``D + 2`` runs ``A, AB_1, ..., AB_D, B`` in which ``AB_i`` is ``A`` with its ``i``-th
  input taken from ``B``. :func:`saltelli_layout` recognises that
  layout in the stored inputs themselves (whatever the distributions, the transform is
  column-wise, so the layout survives it); for any other sampling (Sobol sequence, Latin
  hypercube, random) the indices are not computed and the reason is given. A failed run has no
  metric, so the Saltelli estimator, which needs every run of a block, is used on a metric
  only when every run of the group completed; the success flag (1 = completed) is defined for
  every run, so its indices (how much of the failure variance each input explains) are
  always computed on a Saltelli design.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping

import numpy as np

from fahvctl.campaigns.analysis import (
    SUCCESS,
    choice_inputs,
    groups,
    input_names,
    metric_names,
)

__all__ = [
    "SUCCESS_METRIC",
    "Correlation",
    "SobolResult",
    "Sensitivity",
    "saltelli_layout",
    "saltelli_order",
    "sensitivity",
    "sobol_indices",
    "spearman",
]

SUCCESS_METRIC = "status_ok"
"""Name under which the success flag (1 = completed) is correlated with the inputs."""

MIN_RUNS = 8
"""Fewest runs a rank correlation is computed on."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Correlation:
    """Spearman rank correlation of one metric with one input.

    Attributes
    ----------
    metric, input : str
    rho : float
        In [-1, 1]; NaN when either is constant or too few runs are finite.
    p_value : float
        Two-sided p-value of ``rho = 0``.
    n : int
        Runs used.
    """

    metric: str
    input: str
    rho: float
    p_value: float
    n: int


@dataclasses.dataclass(frozen=True, kw_only=True)
class SobolResult:
    """Sobol indices of one metric, or why there are none.

    Attributes
    ----------
    metric : str
    available : bool
    reason : str
        Why the indices are not available (empty when they are).
    S1, S1_conf, ST, ST_conf : dict
        ``{input: value}``: first-order and total indices with their 95 % bootstrap
        half-widths.
    base_samples : int
        Saltelli base samples ``N`` (runs = ``N (D + 2)``).
    """

    metric: str
    available: bool
    reason: str = ""
    S1: Mapping[str, float] = dataclasses.field(default_factory=dict)
    S1_conf: Mapping[str, float] = dataclasses.field(default_factory=dict)
    ST: Mapping[str, float] = dataclasses.field(default_factory=dict)
    ST_conf: Mapping[str, float] = dataclasses.field(default_factory=dict)
    base_samples: int = 0


@dataclasses.dataclass(frozen=True, kw_only=True)
class Sensitivity:
    """Sensitivities of one controller on one scenario.

    Attributes
    ----------
    controller, scenario : str
    inputs : tuple of str
        The inputs that vary in this group.
    correlations : tuple of Correlation
    sobol : tuple of SobolResult
    layout : str
        Whether the group's runs form a Saltelli design, in words.
    """

    controller: str
    scenario: str
    inputs: tuple[str, ...]
    correlations: tuple[Correlation, ...]
    sobol: tuple[SobolResult, ...]
    layout: str


def spearman(x, y) -> tuple[float, float, int]:
    """Spearman's rho, its p-value and the number of finite pairs used.

    Examples
    --------
    >>> rho, p, n = spearman([1, 2, 3, 4, 5, 6, 7, 8], [1, 4, 9, 16, 25, 36, 49, 64])
    >>> rho, n
    (1.0, 8)
    """
    from scipy.stats import spearmanr

    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    n = int(ok.sum())
    if n < MIN_RUNS or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
        return math.nan, math.nan, n
    res = spearmanr(x[ok], y[ok])
    return float(res.statistic), float(res.pvalue), n


def saltelli_order(X) -> tuple[list[int] | None, str]:
    """The column each ``AB_i`` row replaces, if the rows of ``X`` (runs x inputs) form a
    Saltelli design without second order, in any column order.

    Returns
    -------
    tuple
        ``(order, description)``: ``order[i]`` is the column that row ``1 + i`` of every block
        takes from ``B``; ``(None, reason)`` when ``X`` is not such a design.
    """
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] == 0:
        return None, "no varying input"
    n, d = X.shape
    step = d + 2
    if n % step:
        return None, (
            f"{n} runs are not a multiple of D + 2 = {step} (D = {d} varying inputs): not a "
            "Saltelli design"
        )
    blocks = X.reshape(n // step, step, d)
    A, B = blocks[:, 0, :], blocks[:, -1, :]
    candidates = []
    for i in range(d):
        found = []
        for k in range(d):
            expect = A.copy()
            expect[:, k] = B[:, k]
            if np.array_equal(blocks[:, 1 + i, :], expect):
                found.append(k)
        if not found:
            return None, (
                f"run {1 + i} of a block is not A with one input taken from B: not a "
                "Saltelli design (sampling sobol, lhs or random give no Sobol indices; "
                'sampling = "saltelli" does)'
            )
        candidates.append(found)
    order = [c[0] if len(c) == 1 else None for c in candidates]
    if None in order or sorted(order) != list(range(d)):
        return None, "A and B share values: a degenerate Saltelli design"
    return order, f"Saltelli design: {n // step} base samples x (D + 2) = {n} runs"


def saltelli_layout(X) -> tuple[bool, str]:
    """Whether the rows of ``X`` (runs x inputs) form a Saltelli design without second order.

    Returns
    -------
    tuple
        ``(True, description)`` or ``(False, reason)``.

    Examples
    --------
    >>> from SALib.sample import sobol
    >>> prob = {"num_vars": 2, "names": ["a", "b"], "bounds": [[0, 1], [0, 1]]}
    >>> X = sobol.sample(prob, 8, calc_second_order=False, seed=1)
    >>> saltelli_layout(X)[0], saltelli_layout(X[:, ::-1])[0]
    (True, True)
    >>> saltelli_layout(np.random.default_rng(1).random((16, 2)))[0]
    False
    """
    order, why = saltelli_order(X)
    return order is not None, why


def sobol_indices(X, Y, names, *, seed: int = 0) -> SobolResult:
    """First-order and total Sobol indices (SALib) of ``Y`` over a Saltelli design ``X``."""
    from SALib.analyze import sobol

    order, why = saltelli_order(X)
    if order is None:
        return SobolResult(metric="", available=False, reason=why)
    names = [names[k] for k in order]  # SALib's input i is the one row 1 + i takes from B
    Y = np.asarray(Y, dtype=float)
    if not np.all(np.isfinite(Y)):
        return SobolResult(
            metric="",
            available=False,
            reason=f"{int((~np.isfinite(Y)).sum())} runs have no finite value (failed runs "
            "break the Saltelli blocks)",
        )
    if np.ptp(Y) == 0:
        return SobolResult(metric="", available=False, reason="the metric is constant")
    X = np.asarray(X, dtype=float)[:, order]
    bounds = [[float(lo), float(hi)] for lo, hi in zip(X.min(0), X.max(0), strict=True)]
    problem = {"num_vars": len(names), "names": list(names), "bounds": bounds}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = sobol.analyze(problem, Y, calc_second_order=False, seed=seed)

    def named(key):
        return {n: float(v) for n, v in zip(names, res[key], strict=True)}

    return SobolResult(
        metric="",
        available=True,
        S1=named("S1"),
        S1_conf=named("S1_conf"),
        ST=named("ST"),
        ST_conf=named("ST_conf"),
        base_samples=X.shape[0] // (len(names) + 2),
    )


def sensitivity(table, *, metrics=None, exclude=None) -> list[Sensitivity]:
    """Rank correlations and, on a Saltelli design, Sobol indices, per controller and scenario.

    Parameters
    ----------
    table : RunTable
    metrics : sequence of str, optional
        Metrics to analyse (default: every metric).
    exclude : sequence of str, optional
        Inputs left out (default: the spec's ``choice`` inputs, whose stored value is the
        index of a category: a rank correlation with it would mean nothing).

    Returns
    -------
    list of Sensitivity
    """
    c = table.columns
    metrics = list(metric_names(table) if metrics is None else metrics)
    exclude = set(choice_inputs(table) if exclude is None else exclude)
    run_id = np.asarray(c["run_id"])
    status = np.asarray(c["status"]).astype(str)
    out = []
    for controller, scenario in groups(table):
        idx = np.flatnonzero(
            (np.asarray(c["controller"]) == controller) & (np.asarray(c["scenario"]) == scenario)
        )
        idx = idx[np.argsort(run_id[idx], kind="stable")]
        names = []
        for name in input_names(table):
            if name in exclude:
                continue
            x = np.asarray(c[f"input.{name}"], dtype=float)[idx]
            x = x[np.isfinite(x)]
            if x.size and np.ptp(x) > 0:
                names.append(name)
        X = np.zeros((idx.size, len(names)))
        for j, n in enumerate(names):
            X[:, j] = np.asarray(c[f"input.{n}"], dtype=float)[idx]
        ok = status[idx] == SUCCESS
        corrs = []
        for j, name in enumerate(names):
            rho, p, n = spearman(X[:, j], ok.astype(float))
            corrs.append(Correlation(metric=SUCCESS_METRIC, input=name, rho=rho, p_value=p, n=n))
            for metric in metrics:
                y = np.asarray(c[f"metric.{metric}"], dtype=float)[idx]
                rho, p, n = spearman(X[ok, j], y[ok])
                corrs.append(Correlation(metric=metric, input=name, rho=rho, p_value=p, n=n))
        is_saltelli, layout = saltelli_layout(X)
        sob = []
        if is_saltelli:  # the success flag is defined for every run, failed ones included
            sob.append(
                dataclasses.replace(
                    sobol_indices(X, ok.astype(float), names), metric=SUCCESS_METRIC
                )
            )
        for metric in metrics:
            if not is_saltelli:
                sob.append(SobolResult(metric=metric, available=False, reason=layout))
                continue
            y = np.asarray(c[f"metric.{metric}"], dtype=float)[idx]
            y = np.where(ok, y, np.nan)
            sob.append(dataclasses.replace(sobol_indices(X, y, names), metric=metric))
        out.append(
            Sensitivity(
                controller=controller,
                scenario=scenario,
                inputs=tuple(names),
                correlations=tuple(corrs),
                sobol=tuple(sob),
                layout=layout,
            )
        )
    return out
