"""Figures of a campaign (matplotlib, Agg): envelope maps, metric distributions, sensitivities.

Presentation only: every function reads the outputs of :mod:`fahvctl.campaigns.analysis`,
:mod:`~fahvctl.campaigns.envelope` or :mod:`~fahvctl.campaigns.sensitivity` and returns a
figure; none simulates.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["envelope_map", "metric_histograms", "correlation_chart"]


def _plt():
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    return plt


def envelope_map(cells, *, what: str = "rate"):
    """Map of the success rate (``what="rate"``) or of the median metric (``"median"``) over
    V and h, one panel per controller, each grid point annotated with its value.

    Parameters
    ----------
    cells : list of fahvctl.campaigns.envelope.Cell
    what : {"rate", "median"}

    Returns
    -------
    matplotlib.figure.Figure
    """
    plt = _plt()
    names = list(dict.fromkeys(c.controller for c in cells))
    ncol = min(len(names), 3) or 1
    nrow = max(math.ceil(len(names) / ncol), 1)
    fig, axes = plt.subplots(
        nrow, ncol, figsize=(4.4 * ncol + 1.0, 3.6 * nrow + 0.6), squeeze=False,
        layout="constrained",
    )  # fmt: skip
    values = np.array([getattr(c, what) for c in cells], dtype=float)
    finite = values[np.isfinite(values)]
    if what == "rate":
        vmin, vmax, cmap = 0.0, 1.0, "RdYlGn"
    else:
        vmin = float(finite.min()) if finite.size else 0.0
        vmax = float(finite.max()) if finite.size else 1.0
        vmax = vmax if vmax > vmin else vmin + 1.0
        cmap = "viridis_r"
    metric = cells[0].metric if cells else ""
    label = "success rate [-]" if what == "rate" else f"median {metric}"
    sc = None
    for ax, name in zip(axes.flat, names, strict=False):
        mine = [c for c in cells if c.controller == name]
        V = np.array([c.velocity for c in mine])
        h = np.array([c.altitude for c in mine]) / 1000.0
        z = np.array([getattr(c, what) for c in mine], dtype=float)
        sc = ax.scatter(V, h, c=z, s=900, marker="s", cmap=cmap, vmin=vmin, vmax=vmax)
        bad = ~np.isfinite(z)
        if bad.any():
            ax.scatter(V[bad], h[bad], s=900, marker="s", facecolors="none", edgecolors="k")
        for v, a, value in zip(V, h, z, strict=True):
            ax.annotate(f"{value:.2g}" if math.isfinite(value) else "n/a", (v, a),
                        ha="center", va="center", fontsize=8)  # fmt: skip
        ax.set_title(name)
        ax.set_xlabel("V [ft/s]")
        ax.set_ylabel("h [kft]")
        pad_v = 0.08 * (np.ptp(V) or 500.0)
        pad_h = 0.12 * (np.ptp(h) or 5.0)
        ax.set_xlim(V.min() - pad_v, V.max() + pad_v)
        ax.set_ylim(h.min() - pad_h, h.max() + pad_h)
        ax.grid(True, lw=0.3)
    for ax in list(axes.flat)[len(names) :]:
        ax.set_visible(False)
    if sc is not None:
        fig.colorbar(sc, ax=axes.ravel().tolist(), label=label, shrink=0.6)
    fig.suptitle(f"{label} over the envelope")
    return fig


def metric_histograms(table, metric: str):
    """Distribution of one metric over the completed runs, one histogram per controller."""
    plt = _plt()
    c = table.columns
    ok = np.asarray(c["status"]).astype(str) == "ok"
    y = np.asarray(c[f"metric.{metric}"], dtype=float)
    ctrl = np.asarray(c["controller"]).astype(str)
    fig, ax = plt.subplots(figsize=(8, 3.2))
    for name in dict.fromkeys(ctrl):
        v = y[ok & (ctrl == name)]
        v = v[np.isfinite(v)]
        if v.size:
            ax.hist(v, bins=min(30, max(5, v.size // 5)), histtype="step", lw=1.2, label=name)
    ax.set_xlabel(metric)
    ax.set_ylabel("completed runs")
    ax.set_title(f"{metric} over the completed runs")
    ax.legend(fontsize=7)
    ax.grid(True, lw=0.3)
    fig.tight_layout()
    return fig


def correlation_chart(sens, metric: str):
    """Horizontal bars of Spearman's rho of ``metric`` with each input, for one group."""
    plt = _plt()
    rows = [r for r in sens.correlations if r.metric == metric and math.isfinite(r.rho)]
    fig, ax = plt.subplots(figsize=(7, 0.35 * max(len(rows), 1) + 1.2))
    if rows:
        rows.sort(key=lambda r: abs(r.rho))
        ax.barh([r.input for r in rows], [r.rho for r in rows], color="tab:blue")
    ax.set_xlim(-1, 1)
    ax.axvline(0, color="k", lw=0.6)
    ax.set_xlabel(f"Spearman rho with {metric}")
    ax.set_title(f"{sens.controller} / {sens.scenario}")
    ax.grid(True, lw=0.3, axis="x")
    fig.tight_layout()
    return fig
