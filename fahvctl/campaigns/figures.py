"""Figures of one campaign run (presentation only: reads a result, computes nothing)."""

from __future__ import annotations

import numpy as np

__all__ = ["figure_run"]


def figure_run(result, title: str):
    """V and h against their references, and both inputs (commanded and applied).

    Parameters
    ----------
    result : SimulationResult
        The run.
    title : str
        Figure title (the run id, controller and inputs).

    Returns
    -------
    matplotlib.figure.Figure
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.pyplot as plt

    from fahvctl.studies.plots import mark_run_span

    t = np.asarray(result.time)
    fig, ax = plt.subplots(2, 2, figsize=(11, 7), sharex=True, squeeze=False)
    ax[0, 0].plot(t, result["V"], label="V")
    ax[0, 0].plot(t, result["V_d"], "--", label="V_d")
    ax[0, 0].set_ylabel("V [ft/s]")
    ax[0, 1].plot(t, result["h"], label="h")
    ax[0, 1].plot(t, result["h_d"], "--", label="h_d")
    ax[0, 1].set_ylabel("h [ft]")
    ax[1, 0].plot(t, result["Phi_c_cmd"], lw=0.8, label="commanded")
    ax[1, 0].plot(t, result["Phi_c"], lw=0.8, label="applied")
    ax[1, 0].set_ylabel("Phi_c [-]")
    ax[1, 1].plot(t, np.degrees(result["delta_e_cmd"]), lw=0.8, label="commanded")
    ax[1, 1].plot(t, np.degrees(result["delta_e"]), lw=0.8, label="applied")
    ax[1, 1].set_ylabel("delta_e [deg]")
    for a in ax.flat:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    for a in ax[-1]:
        a.set_xlabel("time [s]")
    note = mark_run_span(ax, result)
    fig.suptitle(title + (f"\n{note}" if note else ""), fontsize=9)
    fig.tight_layout()
    return fig
