"""Figures of the seed study (the paper's Figs. 1-4 and the study's own). Presentation only.

Degrees appear here, at the edge. Every figure names its parameter set, and says so when
that set is illustrative.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "figure_tracking",
    "figure_states",
    "figure_sliding",
    "figure_modes",
    "figure_variants",
    "figure_regularization",
    "figure_sample_time",
]


def _new(rows, cols, size=(11, 7)):
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(rows, cols, figsize=size, sharex=True, squeeze=False)
    return fig, axes


def _finish(fig, axes, cr, title):
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        if cr.case.true_effectiveness < 1.0:
            ax.axvline(cr.case.t_fault, color="firebrick", lw=0.8, ls=":")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    label = cr.params.label()
    fig.suptitle(f"{title}\n{cr.case.label}: {label}", fontsize=10)
    if cr.params.illustrative:
        fig.text(
            0.01, 0.005, "ILLUSTRATIVE parameter set (not published coefficients)",
            fontsize=8, color="firebrick",
        )  # fmt: skip
    fig.tight_layout(rect=(0, 0.02, 1, 0.95))
    return fig


def figure_tracking(cr):
    """Fig. 1 equivalent: V and h tracking, and the inputs Phi_c and delta_e."""
    r = cr.result
    t = r.time
    fig, ax = _new(2, 2)
    v_cmd = cr.trim_point.velocity + cr.case.delta_velocity
    h_cmd = cr.trim_point.altitude + cr.case.delta_altitude
    ax[0, 0].plot(t, r["V"], label="V")
    ax[0, 0].plot(t, r["V_d"], "--", label="V_d (prefiltered)")
    ax[0, 0].axhline(v_cmd, color="k", lw=0.6, label="command")
    ax[0, 0].set_ylabel("V [ft/s]")
    ax[0, 0].legend(fontsize=8)
    ax[0, 1].plot(t, r["h"], label="h")
    ax[0, 1].plot(t, r["h_d"], "--", label="h_d (prefiltered)")
    ax[0, 1].axhline(h_cmd, color="k", lw=0.6, label="command")
    ax[0, 1].set_ylabel("h [ft]")
    ax[0, 1].legend(fontsize=8)
    ax[1, 0].plot(t, r["Phi_c_cmd"], lw=0.8, label="Phi_c commanded")
    ax[1, 0].plot(t, r["Phi_c"], lw=0.8, label="Phi_c applied")
    ax[1, 0].set_ylabel("Phi_c [-]")
    ax[1, 0].legend(fontsize=8)
    ax[1, 1].plot(t, np.degrees(r["delta_e_cmd"]), lw=0.8, label="commanded")
    ax[1, 1].plot(t, np.degrees(r["delta_e"]), lw=0.8, label="applied")
    ax[1, 1].set_ylabel("delta_e [deg]")
    ax[1, 1].legend(fontsize=8)
    return _finish(fig, ax, cr, "Fig. 1: regulated outputs and control inputs")


def figure_states(cr):
    """Fig. 2 equivalent: alpha, Q, the canard delta_c and gamma."""
    r = cr.result
    t = r.time
    fig, ax = _new(2, 2)
    ax[0, 0].plot(t, np.degrees(r["alpha"]))
    ax[0, 0].set_ylabel("alpha [deg]")
    ax[0, 1].plot(t, np.degrees(r["Q"]))
    ax[0, 1].set_ylabel("Q [deg/s]")
    k_ec = cr.params["k_ec"]
    ax[1, 0].plot(t, np.degrees(k_ec * np.asarray(r["delta_e"])))
    ax[1, 0].set_ylabel("delta_c [deg]" + ("" if k_ec else " (no canard in this set)"))
    ax[1, 1].plot(t, np.degrees(r["gamma"]))
    ax[1, 1].set_ylabel("gamma [deg]")
    return _finish(fig, ax, cr, "Fig. 2: other flight states")


def figure_sliding(cr):
    """Fig. 3 equivalent: s_V, s_h, v_hat and theta_hat."""
    r = cr.result
    t = r.time
    fig, ax = _new(2, 2)
    ax[0, 0].plot(t, r["s_V"], lw=0.8)
    ax[0, 0].set_ylabel("s_V [ft/s^2]")
    ax[0, 1].plot(t, r["s_h"], lw=0.8)
    ax[0, 1].set_ylabel("s_h [ft/s^3]")
    ax[1, 0].plot(t, r["v_hat"])
    ax[1, 0].set_ylabel("v_hat")
    ax[1, 1].plot(t, r["theta_hat"], label="theta_hat")
    if cr.case.true_effectiveness < 1.0:
        theta = 1.0 / cr.case.true_effectiveness
        ax[1, 1].axhline(theta, color="k", ls="--", lw=0.8, label=f"true theta = {theta:.3f}")
        ax[1, 1].axhline(3.0, color="gray", ls=":", lw=0.8, label="paper's reading, ~3")
    ax[1, 1].set_ylabel("theta_hat")
    ax[1, 1].legend(fontsize=8)
    return _finish(fig, ax, cr, "Fig. 3: sliding variables and adaptive gains")


def figure_modes(cr):
    """Fig. 4 equivalent: the flexible modes eta_1..3."""
    r = cr.result
    t = r.time
    fig, ax = _new(3, 1, size=(9, 7))
    for i, name in enumerate(("eta1", "eta2", "eta3")):
        ax[i, 0].plot(t, r[name], lw=0.8)
        ax[i, 0].set_ylabel(name)
    return _finish(fig, ax, cr, "Fig. 4: flexible modes")


def figure_variants(results):
    """V and h tracking errors of every case, overlaid."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(2, 1, figsize=(10, 6.5), sharex=True)
    for cr in results:
        r = cr.result
        lbl = cr.case.label + ("" if r.success else f" (stopped t={r.final_time:.1f} s)")
        ax[0].plot(r.time, np.asarray(r["V"]) - np.asarray(r["V_d"]), lw=0.9, label=lbl)
        ax[1].plot(r.time, np.asarray(r["h"]) - np.asarray(r["h_d"]), lw=0.9, label=lbl)
    ax[0].set_ylabel("e_V = V - V_d [ft/s]")
    ax[1].set_ylabel("e_h = h - h_d [ft]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    ax[1].set_yscale("symlog", linthresh=1.0)
    ax[0].set_yscale("symlog", linthresh=1.0)
    fig.suptitle("Tracking errors: the paper's law and the calibrated chain, both parameter sets")
    fig.tight_layout()
    return fig


def figure_regularization(results):
    """Effect of the s/||s|| regularization: tracking error and chattering against epsilon."""
    import matplotlib.pyplot as plt

    eps = np.array([cr.case.s_regularization for cr in results], dtype=float)
    ok = np.array([cr.result.success for cr in results])
    ev = np.array([abs(cr.metrics.get("V_tracking", {}).get("final_error", math.nan))
                   for cr in results])  # fmt: skip
    eh = np.array([abs(cr.metrics.get("h_tracking", {}).get("final_error", math.nan))
                   for cr in results])  # fmt: skip
    chat = np.array(
        [math.degrees(cr.metrics["inputs"]["delta_e"]["chattering_index_per_s"])
         for cr in results]
    )  # fmt: skip
    sat = np.array([cr.metrics["inputs"]["delta_e"]["saturated_time_s"] for cr in results])
    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    ax[0].loglog(eps, np.maximum(ev, 1e-4), "o-", label="|e_V(end)| [ft/s]")
    ax[0].loglog(eps, np.maximum(eh, 1e-4), "s-", label="|e_h(end)| [ft]")
    ax[0].set_title("final tracking error")
    ax[1].loglog(eps, np.maximum(chat, 1e-4), "o-")
    ax[1].set_title("elevator chattering [deg/s of total variation]")
    ax[2].semilogx(eps, sat, "o-")
    ax[2].set_title("time elevator saturated [s]")
    for a in ax:
        a.set_xlabel("epsilon in s/(||s|| + epsilon)")
        a.grid(alpha=0.3, which="both")
        for e_, good in zip(eps, ok, strict=True):
            if not good:
                a.axvline(e_, color="firebrick", ls=":", lw=1)
    ax[0].legend(fontsize=8)
    fig.suptitle(f"s/||s|| regularization, {results[0].case.label.rsplit('-eps', 1)[0]}")
    fig.tight_layout()
    return fig


def figure_sample_time(rows, label: str):
    """Residual error, sliding-variable RMS and chattering against the sample time, one line
    per variant; runs in the chattering regime are marked with crosses."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(1, 3, figsize=(13, 4))
    variants = sorted({r["variant"] for r in rows})
    for v in variants:
        good = sorted((r for r in rows if r["variant"] == v and r["success"]),
                      key=lambda r: r["sample_time_s"])  # fmt: skip
        if not good:
            continue
        T = np.array([r["sample_time_s"] for r in good]) * 1e3
        cyc = np.array([r["chattering_regime"] for r in good])
        series = (
            (0, "rms_e_V", f"RMS e_V [ft/s], {v}", 1.0),
            (0, "rms_e_h", f"RMS e_h [ft], {v}", 1.0),
            (1, "rms_s_V", f"s_V, {v}", 1.0),
            (1, "rms_s_h", f"s_h, {v}", 1.0),
            (2, "chattering_Phi_c_per_s", f"Phi_c [1/s], {v}", 1.0),
            (2, "chattering_delta_e_per_s", f"delta_e [deg/s], {v}", 180.0 / math.pi),
        )
        for k, key, lbl, scale in series:
            y = np.maximum(np.array([r[key] for r in good]) * scale, 1e-12)
            (line,) = ax[k].loglog(T, y, "o-", label=lbl)
            if cyc.any():
                ax[k].loglog(T[cyc], y[cyc], "x", color="firebrick", ms=10)
    ax[0].set_title("residual tracking error (last 50 s)")
    ax[1].set_title("RMS of s about its mean (last 50 s)")
    ax[2].set_title("chattering index (total variation / s)")
    for a in ax:
        a.set_xlabel("controller sample time [ms]")
        a.grid(alpha=0.3, which="both")
        a.legend(fontsize=7)
    bad = [r["label"] for r in rows if not r["success"]]
    title = f"Sample-time study, {label}; red x: chattering regime"
    fig.suptitle(title + (f" (diverged: {', '.join(bad)})" if bad else ""), fontsize=10)
    fig.tight_layout()
    return fig
