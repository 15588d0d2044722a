"""Figures for trims and linear models. Presentation only: reads results, computes no physics.

Degrees appear here, at the edge, with ``_deg`` names.
"""

from __future__ import annotations

import math

import numpy as np

from fahvctl.model.linearize import LinearModel
from fahvctl.model.trim import SPEED_OF_SOUND_85KFT, TrimMap

__all__ = ["plot_trim_map", "plot_poles"]


def _illustrative_note(fig, params) -> None:
    if params.illustrative:
        fig.text(
            0.01,
            0.005,
            f"parameter set '{params.name}' is ILLUSTRATIVE (not published coefficients)",
            fontsize=8,
            color="firebrick",
        )


def plot_trim_map(tmap: TrimMap, *, fig=None):
    """Contours of alpha, delta_e and Phi at trim over the (V, h) grid.

    Points that failed to trim are blank; points outside the configured limits are marked
    with a cross.

    Parameters
    ----------
    tmap : TrimMap
        From :func:`fahvctl.model.trim.trim_map`.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into (a new one by default).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if fig is None:
        fig = plt.figure(figsize=(13, 4))
    axes = fig.subplots(1, 3, sharey=True)
    mach = tmap.velocities / SPEED_OF_SOUND_85KFT
    hk = tmap.altitudes / 1000.0
    panels = (
        ("alpha_deg", np.degrees(tmap.alpha), "angle of attack [deg]"),
        ("delta_e_deg", np.degrees(tmap.delta_e), "elevator [deg]"),
        ("Phi", tmap.Phi, "fuel-equivalence ratio Phi [-]"),
    )
    bad = ~tmap.within_limits & tmap.success
    for ax, (_, data, title) in zip(axes, panels, strict=True):
        if np.isfinite(data).sum() >= 4 and min(data.shape) >= 2:
            cs = ax.contourf(mach, hk, data, levels=12, cmap="viridis")
            fig.colorbar(cs, ax=ax)
        else:
            ax.pcolormesh(mach, hk, data, shading="auto")
        mm, hh = np.meshgrid(mach, hk)
        if bad.any():
            ax.plot(mm[bad], hh[bad], "rx", ms=6, label="outside limits")
            ax.legend(loc="lower right", fontsize=8)
        if (~tmap.success).any():
            ax.plot(mm[~tmap.success], hh[~tmap.success], "ko", mfc="none", label="no trim")
        ax.set_title(title)
        ax.set_xlabel("Mach (85 kft speed of sound)")
    axes[0].set_ylabel("altitude [kft]")
    fig.suptitle(
        f"Trim map, {tmap.params.name}, gamma = {math.degrees(tmap.gamma):.1f} deg", fontsize=11
    )
    _illustrative_note(fig, tmap.params)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig


def plot_poles(models: LinearModel | list[LinearModel], *, fig=None, labels=None):
    """Pole map (full view and a zoom on the rigid-body poles), with classifications.

    Parameters
    ----------
    models : LinearModel or list of LinearModel
        One or several linearizations to overlay.
    fig : matplotlib.figure.Figure, optional
        Figure to draw into.
    labels : list of str, optional
        Legend labels, one per model.

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib.pyplot as plt

    if isinstance(models, LinearModel):
        models = [models]
    if labels is None:
        labels = [m.trim_point.params.name for m in models]
    if fig is None:
        fig = plt.figure(figsize=(12, 4.5))
    ax_full, ax_zoom = fig.subplots(1, 2)
    markers = "xo+sd^"
    for k, (lm, label) in enumerate(zip(models, labels, strict=True)):
        poles = lm.poles
        zeros = lm.zeros_h_delta_e
        mk = markers[k % len(markers)]
        for ax in (ax_full, ax_zoom):
            ax.plot(poles.real, poles.imag, mk, ms=8, mfc="none", label=f"poles, {label}")
            ax.plot(
                zeros.real, zeros.imag, "o", ms=5, alpha=0.5, label=f"zeros h/delta_e, {label}"
            )
        for mode in lm.modes if k == 0 else ():
            if mode.classification.startswith("elastic") or mode.classification == "engine":
                ax_full.annotate(
                    mode.classification, (mode.pole.real, mode.pole.imag), fontsize=7,
                    xytext=(4, 4), textcoords="offset points",
                )  # fmt: skip
            elif mode.frequency > 0.1:
                ax_zoom.annotate(
                    mode.classification, (mode.pole.real, mode.pole.imag), fontsize=7,
                    xytext=(4, 4), textcoords="offset points",
                )  # fmt: skip
    for ax in (ax_full, ax_zoom):
        ax.axvline(0.0, color="k", lw=0.6)
        ax.axhline(0.0, color="k", lw=0.6)
        ax.set_xlabel("real [rad/s]")
        ax.set_ylabel("imaginary [rad/s]")
        ax.grid(alpha=0.3)
    ax_full.set_xlim(-25, 15)
    far = [z for lm in models for z in lm.zeros_h_delta_e if not -25 <= z.real <= 15]
    if far:
        ax_full.text(
            0.02, 0.02, "off scale: zeros at " + ", ".join(f"{z.real:.0f}" for z in far),
            transform=ax_full.transAxes, fontsize=7,
        )  # fmt: skip
    ax_zoom.set_xlim(-6, 6)
    ax_zoom.set_ylim(-6, 6)
    ax_full.set_title("all poles (elastic and engine modes labelled)")
    ax_zoom.set_title("rigid-body zoom")
    ax_full.legend(fontsize=7, loc="upper left")
    _illustrative_note(fig, models[0].trim_point.params)
    fig.tight_layout(rect=(0, 0.03, 1, 1))
    return fig
