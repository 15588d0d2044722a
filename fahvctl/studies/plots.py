"""Figures of the seed study (the paper's Figs. 1-4 and the study's own). Presentation only.

Degrees appear here, at the edge. Every figure names its parameter set, and says so when
that set is illustrative.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = [
    "mark_run_span",
    "scale_to_band",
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


def _stop_reason(result) -> str:
    """The engine's reason for stopping, without its leading "diverged at t = ... s: "."""
    return result.message.split(": ", 1)[-1] if ": " in result.message else result.message


def mark_run_span(axes, result) -> str:
    """Draw every panel on the run's own time span and mark where a diverged run stopped.

    The x axis ends at the last recorded sample (a run that stopped at 3.4 s is drawn on
    0-3.4 s, not on its planned horizon; 2 % more for a diverged run, to show the marker).
    A diverged run gets a dashed red line at its stop time on every panel
    (``gid="divergence"``).

    Returns
    -------
    str
        For a diverged run, the note to show on the figure (stop time and the engine's
        reason); otherwise ``""``.
    """
    axes = list(np.ravel(axes))
    t = np.asarray(result.time)
    if t.size == 0:
        return "" if result.success else f"no sample recorded: {result.message}"
    t0, t_end = float(t[0]), float(t[-1])
    # a diverged run keeps 2 % of room after its stop so the marker is not on the frame
    right = t_end + (0.0 if result.success else 0.02 * (t_end - t0))
    for ax in axes:
        if right > t0:
            ax.set_xlim(t0, right)
        if not result.success:
            ax.axvline(t_end, color="firebrick", ls="--", lw=1.0, gid="divergence")
    if result.success:
        return ""
    return f"DIVERGED at t = {t_end:.4g} s (dashed red line): {_stop_reason(result)}"


def scale_to_band(ax, values, lower: float, upper: float, unit: str = "") -> None:
    """Keep an input panel on the actuator's band when the command leaves it far behind.

    When the plotted ``values`` leave ``[lower, upper]`` by more than half the band's width
    (a diverging command of 1e6), the y axis shows the band with that margin and a note
    gives the extreme value, instead of being set by it.
    """
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if values.size == 0:
        return
    pad = 0.5 * (upper - lower)
    lo, hi = float(values.min()), float(values.max())
    if lo >= lower - pad and hi <= upper + pad:
        return
    ax.set_ylim(lower - pad, upper + pad)
    extreme = hi if hi - upper >= lower - lo else lo
    ax.text(
        0.01, 0.02, f"command off scale (reaches {extreme:.3g}{unit})",
        transform=ax.transAxes, fontsize=7, color="firebrick", gid="off-scale",
        bbox={"facecolor": "white", "edgecolor": "none", "alpha": 0.8, "pad": 1},
    )  # fmt: skip


def _finish(fig, axes, cr, title):
    for ax in axes.flat:
        ax.grid(alpha=0.3)
        if cr.case.true_effectiveness < 1.0:
            ax.axvline(cr.case.t_fault, color="firebrick", lw=0.8, ls=":")
    note = mark_run_span(axes, cr.result)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    label = cr.params.label()
    fig.suptitle(f"{title}\n{cr.case.label}: {label}", fontsize=10)
    if cr.params.illustrative:
        fig.text(
            0.01, 0.005, "ILLUSTRATIVE parameter set (not published coefficients)",
            fontsize=8, color="firebrick",
        )  # fmt: skip
    top = 0.95
    if note:
        fig.text(0.5, 0.915, note, ha="center", va="top", fontsize=8, color="firebrick",
                 gid="divergence-note")  # fmt: skip
        top = 0.89
    fig.tight_layout(rect=(0, 0.02, 1, top))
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
    scale_to_band(ax[1, 0], r["Phi_c_cmd"], cr.params["Phi_min"], cr.params["Phi_max"])
    ax[1, 1].plot(t, np.degrees(r["delta_e_cmd"]), lw=0.8, label="commanded")
    ax[1, 1].plot(t, np.degrees(r["delta_e"]), lw=0.8, label="applied")
    ax[1, 1].set_ylabel("delta_e [deg]")
    ax[1, 1].legend(fontsize=8)
    scale_to_band(
        ax[1, 1],
        np.degrees(r["delta_e_cmd"]),
        math.degrees(cr.params["delta_e_min"]),
        math.degrees(cr.params["delta_e_max"]),
        " deg",
    )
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
    t_end = 0.0
    for cr in results:
        r = cr.result
        lbl = cr.case.label + ("" if r.success else f" (stopped t={r.final_time:.1f} s)")
        for a, (sig, ref) in zip(ax, (("V", "V_d"), ("h", "h_d")), strict=True):
            e = np.asarray(r[sig]) - np.asarray(r[ref])
            (line,) = a.plot(r.time, e, lw=0.9, label=lbl)
            if not r.success and r.time.size:
                a.plot(r.time[-1], e[-1], "x", ms=9, color=line.get_color(), gid="divergence")
        if r.time.size:
            t_end = max(t_end, float(r.time[-1]))
    if t_end > 0:
        ax[1].set_xlim(0.0, t_end)
    ax[0].set_ylabel("e_V = V - V_d [ft/s]")
    ax[1].set_ylabel("e_h = h - h_d [ft]")
    ax[1].set_xlabel("time [s]")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    ax[1].set_yscale("symlog", linthresh=1.0)
    ax[0].set_yscale("symlog", linthresh=1.0)
    fig.suptitle(
        "Tracking errors: the paper's law and the calibrated chain, both parameter sets"
        + ("; x: where a run stopped" if not all(cr.result.success for cr in results) else "")
    )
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
