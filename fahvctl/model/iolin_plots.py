"""Figures for the input-output linearization (presentation only; reads results).

:func:`plot_input_matrix_map` draws an :class:`fahvctl.model.iolin.InputMatrixMap`: the smallest
``|det B|`` and the largest ``cond B`` over alpha at each (V, h), with the worst points marked.
"""

from __future__ import annotations

import math

import numpy as np

from fahvctl.model.iolin import InputMatrixMap

__all__ = ["plot_input_matrix_map"]


def plot_input_matrix_map(result: InputMatrixMap, *, fig=None):
    """Plot det B and cond B over the (V, h) grid, worst case over alpha.

    Parameters
    ----------
    result : InputMatrixMap
        From :func:`fahvctl.model.iolin.input_matrix_map`.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into; a new one otherwise.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    vs, hs = result.velocities, result.altitudes / 1e3
    panels = (
        (
            np.log10(np.abs(result.det)).min(axis=2),
            "log10 min over alpha |det B|",
            result.worst_det_point,
        ),
        (
            np.log10(result.cond).max(axis=2),
            "log10 max over alpha cond B",
            result.worst_cond_point,
        ),
    )
    for ax, (data, title, worst) in zip(axes, panels, strict=True):
        if vs.size > 1 and hs.size > 1:
            cs = ax.contourf(vs, hs, data.T, levels=20)
            fig.colorbar(cs, ax=ax)
        else:
            ax.scatter(np.repeat(vs, hs.size), np.tile(hs, vs.size), c=data.ravel())
        ax.plot(worst[0], worst[1] / 1e3, "rx", ms=10, mew=2)
        ax.annotate(
            f"worst: alpha = {math.degrees(worst[2]):.1f} deg",
            (worst[0], worst[1] / 1e3),
            textcoords="offset points",
            xytext=(6, 6),
            color="r",
        )
        ax.set_xlabel("V [ft/s]")
        ax.set_ylabel("h [kft]")
        ax.set_title(title)
    fig.suptitle(
        f"Input matrix B of the design model, {result.params.name} "
        f"(gamma = {math.degrees(result.gamma):.1f} deg, Phi = {result.Phi:.3f}); "
        + ("nonsingular on the grid" if result.nonsingular else "SINGULAR on the grid"),
        fontsize=10,
    )
    return fig
