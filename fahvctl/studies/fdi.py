"""The fault detection, isolation and estimation study, and passive against active FTC.

Cases (:func:`fdi_cases`): the seed manoeuvre (V + 100 ft/s, h + 1000 ft from Mach 8 / 85 kft)
with single and double faults of every kind the engine has, some with the onset during the
manoeuvre, plus a steady cruise with the elevator stuck at its trim deflection, each flown by
four controllers: the SMC and the LQR, each passive (the base law's commands, with the block
only monitoring) and active (reconfigured by the estimated effectiveness and bias). Fault-free
seeded runs of the passive controllers give the false-alarm rate.

All runs measure the plant through the engine's sensor block, seeded per run
(:func:`study_sensors`): by default every state with the white noise of :data:`STUDY_NOISE`,
or the illustrative flight set (elastic states unmeasured; the SMC controllers only). They run
in :func:`fahvctl.simulate_many` with the thread backend (the campaign machinery is not used).

:func:`run_study` returns a JSON-ready document; :func:`write_study` writes it with the
figures and the report.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
from pathlib import Path

import numpy as np

from fahvctl.designs.fdi_detect import kind_label
from fahvctl.model.signals import X_H, X_V
from fahvctl.sim.actuators import Fault, healthy_actuator
from fahvctl.sim.signals import R_H_D, R_V_D

__all__ = ["STUDY_NOISE", "study_sensors", "FDICase", "fdi_cases", "run_study", "write_study"]

STUDY_NOISE = (0.1, 1e-5, 0.5, 1e-5, 1e-5, 1e-5, 1e-4, 1e-5, 1e-4, 1e-5, 1e-4, 1e-4, 1e-4)
"""Standard deviations of the study's measurement noise on the 13 states [ft/s, rad, ft,
rad, rad/s, -, 1/s, -, 1/s, -, 1/s, -, 1/s]: illustrative values, not a sensor data sheet
(every state is measured, since the LQR feeds back all 13)."""


SENSOR_SETS = ("study", "flight")
"""``"study"``: every state measured with :data:`STUDY_NOISE` (all controllers);
``"flight"``: :func:`fahvctl.sim.sensors.flight_sensors` (elastic states unmeasured, so only
the SMC variants, which do not feed them back, can fly)."""


def study_sensors(seed: int, which: str = "study"):
    """The study's sensor block (``SENSOR_SETS``), seeded."""
    if which == "flight":
        from fahvctl.sim.sensors import flight_sensors

        return flight_sensors(seed=seed)
    if which != "study":
        raise ValueError(f"sensors must be one of {SENSOR_SETS}, not {which!r}")
    from fahvctl.model.physics import STATE_NAMES
    from fahvctl.sim.sensors import SensorChannel, Sensors

    pairs = zip(STATE_NAMES, STUDY_NOISE, strict=True)
    return Sensors(
        channels={n: SensorChannel(noise_std=s) for n, s in pairs},
        seed=seed,
        name="fdi-study",
        source="illustrative (fahvctl.studies.fdi.STUDY_NOISE, docs/fdi.md s1)",
    )


_TRIM = {"chain_offset": "trim"}
CONTROLLERS = (
    ("afts-smc-fdi", "afts-smc-ftc", False, {}),
    ("afts-smc-ftc", "afts-smc-ftc", True, {}),
    ("afts-smc-trim-fdi", "afts-smc-ftc", False, _TRIM),
    ("afts-smc-trim-ftc", "afts-smc-ftc", True, _TRIM),
    ("lqr-fdi", "lqr-ftc", False, {}),
    ("lqr-ftc", "lqr-ftc", True, {}),
)
"""(label, registry name, reconfigure, options): the paper's SMC, the SMC with the trim
calibration of its derivative chain (``afts-smc-trim``), the LQR; "-fdi" passive (the base
law's commands, monitored), "-ftc" active."""

CHANNELS = ("Phi_c", "delta_e")


@dataclasses.dataclass(frozen=True, kw_only=True)
class FDICase:
    """One fault case.

    Attributes
    ----------
    name, description : str
    faults : tuple of (str, Fault)
        ``(channel, fault)`` pairs (channel ``"Phi_c"`` or ``"delta_e"``).
    delta_velocity, delta_altitude : float
        Manoeuvre steps [ft/s, ft] (0: steady cruise).
    identifiable : str
        What the signals can tell, stated before the run (docs/fdi.md s4).
    """

    name: str
    description: str
    faults: tuple = ()
    delta_velocity: float = 100.0
    delta_altitude: float = 1000.0
    identifiable: str = ""

    def true_kind(self, channel: str) -> str:
        """Kind of the fault on ``channel`` (``"none"`` without one)."""
        for c, f in self.faults:
            if c == channel:
                return f.kind
        return "none"

    def fault(self, channel: str) -> Fault | None:
        """The fault on ``channel``, or None."""
        for c, f in self.faults:
            if c == channel:
                return f
        return None


def _loe(t, e):
    return Fault(kind="loss_of_effectiveness", t_fault=t, effectiveness=e)


def fdi_cases() -> tuple[FDICase, ...]:
    """The study's fault cases (the onset at 20-40 s is during the manoeuvre)."""
    return (
        FDICase(
            name="seed-equal-loss",
            description="E = 0.7 on both channels at 100 s (the seed's fault, steady flight)",
            faults=(("Phi_c", _loe(100.0, 0.7)), ("delta_e", _loe(100.0, 0.7))),
            identifiable="each channel is seen separately (engine states, pitch rate): equal "
            "loss is detectable; in steady flight E and b are not separable",
        ),
        FDICase(
            name="unequal-loss",
            description="E1 = 0.6 (Phi_c), E2 = 0.8 (delta_e) at 30 s, during the manoeuvre",
            faults=(("Phi_c", _loe(30.0, 0.6)), ("delta_e", _loe(30.0, 0.8))),
            identifiable="yes while the commands move",
        ),
        FDICase(
            name="elevator-loe",
            description="E2 = 0.6 at 20 s, during the manoeuvre",
            faults=(("delta_e", _loe(20.0, 0.6)),),
            identifiable="yes while the command moves",
        ),
        FDICase(
            name="elevator-bias",
            description="elevator bias +0.02 rad at 20 s",
            faults=(("delta_e", Fault(kind="bias", t_fault=20.0, bias=0.02)),),
            identifiable="yes while the command moves",
        ),
        FDICase(
            name="engine-bias",
            description="Phi_c bias -0.05 at 40 s",
            faults=(("Phi_c", Fault(kind="bias", t_fault=40.0, bias=-0.05)),),
            identifiable="yes while the command moves",
        ),
        FDICase(
            name="elevator-stuck",
            description="elevator stuck at its 30 s value, during the manoeuvre",
            faults=(("delta_e", Fault(kind="stuck", t_fault=30.0)),),
            identifiable="detected once the command leaves the stuck value",
        ),
        FDICase(
            name="elevator-stuck-at-trim",
            description="steady cruise, elevator stuck at 50 s at the trim deflection",
            faults=(("delta_e", Fault(kind="stuck", t_fault=50.0)),),
            delta_velocity=0.0,
            delta_altitude=0.0,
            identifiable="NOT identifiable: while the command stays at the trim deflection "
            "the stuck surface applies exactly what is asked",
        ),
        FDICase(
            name="engine-float",
            description="Phi_c floats (applied 0) at 60 s",
            faults=(("Phi_c", Fault(kind="float", t_fault=60.0)),),
            identifiable="yes (applied input 0)",
        ),
    )


def _build(trim_point, registry_name, reconfigure, options, sample_time, sensors):
    from fahvctl.designs import create

    return create(
        registry_name,
        trim_point,
        reconfigure=reconfigure,
        sample_time=sample_time,
        noise_std=study_sensors(0, sensors),
        **options,
    )


def _reference(case: FDICase, velocity: float, altitude: float):
    from fahvctl.sim.references import prefilter_reference

    return prefilter_reference(
        velocity,
        altitude,
        delta_velocity=case.delta_velocity,
        delta_altitude=case.delta_altitude,
        omega=0.06,
        zeta=0.95,
    )


def _actuator(params, case: FDICase):
    act = healthy_actuator(params)
    for channel, fault in case.faults:
        act = dataclasses.replace(
            act, **{channel: dataclasses.replace(getattr(act, channel), fault=fault)}
        )
    return act


def _final(res, name):
    i = res.controller_state_names.index(name)
    return float(res.controller_states[-1, i])


def _series(res, name):
    if name in res.controller_state_names:
        return np.asarray(res.controller_states[:, res.controller_state_names.index(name)])
    return np.asarray(res.diagnostics[:, res.diagnostic_names.index(name)])


EVALUATION_DELAY = 20.0
"""Estimates are compared with the truth this long after the onset [s] (or at the end of a
fault-free channel's run); a run that stopped earlier has no estimate error."""


def _at(res, name, k):
    if name in res.controller_state_names:
        return float(res.controller_states[k, res.controller_state_names.index(name)])
    return float(res.diagnostics[k, res.diagnostic_names.index(name)])


def _channel_metrics(res, case: FDICase, channel: str, ci: int, t_final: float) -> dict:
    fault = case.fault(channel)
    alarm = _final(res, f"alarm_{channel}") != 0.0
    t_alarm = _final(res, f"t_alarm_{channel}") if alarm else None
    kind = kind_label(_final(res, f"kind_{channel}")) if alarm else "none"
    row = {
        "channel": channel,
        "true_kind": case.true_kind(channel),
        "t_fault": None if fault is None else fault.t_fault,
        "alarm": bool(alarm),
        "t_alarm": t_alarm,
        "isolated_kind": kind,
        "t_isolated": _final(res, f"t_kind_{channel}") if alarm else None,
        "kind_param": _final(res, f"kind_param_{channel}") if alarm else None,
    }
    if fault is None:
        row["false_alarm"] = bool(alarm)
        row["detection_delay_s"] = None
    else:
        early = alarm and t_alarm < fault.t_fault
        row["false_alarm"] = bool(early)
        row["detection_delay_s"] = (t_alarm - fault.t_fault) if alarm and not early else None
        row["missed"] = not alarm
    row["correct_isolation"] = kind == row["true_kind"]
    # estimates against the truth, EVALUATION_DELAY after the onset (the end without a fault)
    t = np.asarray(res.time)
    t_eval = t_final if fault is None else min(fault.t_fault + EVALUATION_DELAY, t_final)
    reached = len(t) > 0 and res.success or (len(t) > 0 and t[-1] >= t_eval)
    k = int(np.searchsorted(t, t_eval - 1e-9)) if len(t) else 0
    k = min(k, len(t) - 1)
    row["t_evaluation"] = t_eval if reached else None
    e_true = 1.0
    b_true = 0.0
    if fault is not None and fault.kind == "loss_of_effectiveness":
        e_true = fault.effectiveness
    elif fault is not None and fault.kind == "bias":
        b_true = fault.bias
    elif fault is not None and fault.kind in ("stuck", "float"):
        e_true = 0.0
        b_true = float(res.inputs_applied[k, ci]) if reached else float("nan")
    for est in ("rls", "kf"):
        if not reached:
            for q in ("E", "b", "E_error", "b_error", "applied_error"):
                row[f"{est}_{q}"] = None
            continue
        e_hat = _at(res, f"{est}_E_{channel}", k)
        b_hat = _at(res, f"{est}_b_{channel}", k)
        # the command the estimate was learnt on is the one held before sample k
        u = float(res.inputs_commanded[k, ci])
        applied = float(res.inputs_applied[k, ci])
        row[f"{est}_E"] = e_hat
        row[f"{est}_b"] = b_hat
        row[f"{est}_E_error"] = e_hat - e_true
        row[f"{est}_b_error"] = b_hat - b_true
        row[f"{est}_applied_error"] = e_hat * u + b_hat - applied
    row["E_true"] = e_true
    row["b_true"] = b_true
    return row


def _tracking(res, t_from: float) -> dict:
    t = np.asarray(res.time)
    w = t >= t_from
    ev = np.asarray(res.states[:, X_V]) - np.asarray(res.references[:, R_V_D])
    eh = np.asarray(res.states[:, X_H]) - np.asarray(res.references[:, R_H_D])
    if not np.any(w):
        return {"rms_e_V": None, "rms_e_h": None, "max_abs_e_V": None, "max_abs_e_h": None}
    return {
        "rms_e_V": float(np.sqrt(np.mean(ev[w] ** 2))),
        "rms_e_h": float(np.sqrt(np.mean(eh[w] ** 2))),
        "max_abs_e_V": float(np.max(np.abs(ev[w]))),
        "max_abs_e_h": float(np.max(np.abs(eh[w]))),
    }


def run_study(
    *,
    t_final: float = 150.0,
    sample_time: float = 1e-3,
    false_alarm_runs: int = 12,
    false_alarm_t_final: float = 150.0,
    cases: tuple | None = None,
    max_workers: int | None = 2,
    progress: bool = True,
    sensors: str = "study",
) -> dict:
    """Run every case with every controller, and the fault-free runs.

    Parameters
    ----------
    t_final : float
        Duration of each fault run [s].
    sample_time : float
        Controller period [s].
    false_alarm_runs : int
        Seeded fault-free runs per passive controller.
    false_alarm_t_final : float
        Duration of each fault-free run [s].
    cases : tuple of FDICase, optional
        Default :func:`fdi_cases` (with onsets before ``t_final``).
    max_workers : int, optional
        Threads of :func:`fahvctl.simulate_many`.
    progress : bool
        Progress bar on stderr.
    sensors : str
        One of ``SENSOR_SETS``.

    Returns
    -------
    dict
        ``runs`` (per case and controller: status, tracking, per-channel FDI metrics),
        ``false_alarms``, ``summary``, ``series`` (decimated time histories for the
        figures; not JSON-dumped whole).
    """
    from fahvctl import load_parameters, simulate_many, trim

    params = load_parameters("flexible")
    velocity, altitude = 7710.0, 85000.0
    tp = trim(velocity, altitude, params=params)
    cases = tuple(fdi_cases() if cases is None else cases)
    cases = tuple(c for c in cases if all(f.t_fault < t_final for _, f in c.faults))
    study_sensors(0, sensors)  # an unknown set fails before any run
    controllers = tuple(c for c in CONTROLLERS if sensors != "flight" or "smc" in c[0])
    configs, keys = [], []
    for i, case in enumerate(cases):
        for label, reg, reconf, opts in controllers:
            ctrl = _build(tp, reg, reconf, opts, sample_time, sensors)
            configs.append(
                {
                    "plant_params": params,
                    "controller": ctrl,
                    "reference": _reference(case, velocity, altitude),
                    "x0": np.array(tp.states),
                    "t_final": t_final,
                    "sample_time": sample_time,
                    "actuator": _actuator(params, case),
                    "sensors": study_sensors(1000 + i, sensors),
                    "record_every": 50,
                }
            )
            keys.append(("fault", case, label))
    healthy = FDICase(name="fault-free", description="seed manoeuvre, no fault")
    for j in range(false_alarm_runs):
        for label, reg, reconf, opts in controllers:
            if reconf:
                continue
            ctrl = _build(tp, reg, False, opts, sample_time, sensors)
            configs.append(
                {
                    "plant_params": params,
                    "controller": ctrl,
                    "reference": _reference(healthy, velocity, altitude),
                    "x0": np.array(tp.states),
                    "t_final": false_alarm_t_final,
                    "sample_time": sample_time,
                    "actuator": healthy_actuator(params),
                    "sensors": study_sensors(j, sensors),
                    "record_every": 500,
                }
            )
            keys.append(("healthy", healthy, label))
    results = simulate_many(configs, max_workers=max_workers, progress=progress, backend="threads")
    runs, series = [], {}
    fa = {label: {"runs": 0, "hours": 0.0, "alarms": 0, "alarm_channels": [],
                  "max_g_over_h": [0.0, 0.0], "z_std": [[], []]}
          for label, _, r, _ in controllers if not r}  # fmt: skip
    for (kind, case, label), cfg, res in zip(keys, configs, results, strict=True):
        if kind == "healthy":
            entry = fa[label]
            entry["runs"] += 1
            entry["hours"] += float(res.final_time) / 3600.0
            derived = cfg["controller"].provenance["fdi"]["derived"]
            t = np.asarray(res.time)
            armed = t >= cfg["controller"].provenance["fdi"]["tuning"]["t_arm"] + 1.0
            for ci, ch in enumerate(CHANNELS):
                if len(t) and _final(res, f"alarm_{ch}") != 0.0:
                    entry["alarms"] += 1
                    entry["alarm_channels"].append(ch)
                g = np.maximum(_series(res, f"cusum_pos_{ch}"), _series(res, f"cusum_neg_{ch}"))
                h = derived["cusum_threshold_sigmas"][ci]
                if len(g):
                    entry["max_g_over_h"][ci] = max(entry["max_g_over_h"][ci], float(g.max() / h))
                z = _series(res, f"z_{ch}")[armed]
                if len(z):
                    entry["z_std"][ci].append(float(np.std(z)))
            continue
        t_fault = min(f.t_fault for _, f in case.faults)
        row = {
            "case": case.name,
            "controller": label,
            "success": bool(res.success),
            "message": res.message,
            "final_time": float(res.final_time),
            "tracking_after_fault": _tracking(res, t_fault),
            "channels": [
                _channel_metrics(res, case, ch, ci, t_final) for ci, ch in enumerate(CHANNELS)
            ],
        }
        runs.append(row)
        series[(case.name, label)] = _figure_series(res, cfg["controller"])
    for entry in fa.values():
        hours = entry["hours"]
        entry["false_alarms_per_hour"] = entry["alarms"] / hours if hours > 0 else None
        # exact Poisson 95 % upper bound on the rate (with zero alarms: 3.0 / hours)
        entry["false_alarms_per_hour_upper95"] = (
            _poisson_upper(entry["alarms"]) / hours if hours > 0 else None
        )
        entry["z_std"] = [float(np.mean(v)) if v else None for v in entry["z_std"]]
    ctrl0 = configs[0]["controller"]
    return {
        "cases": [
            {
                "name": c.name,
                "description": c.description,
                "identifiable": c.identifiable,
                "faults": [{"channel": ch, **f.as_dict()} for ch, f in c.faults],
                "delta_velocity": c.delta_velocity,
                "delta_altitude": c.delta_altitude,
            }
            for c in cases
        ],
        "runs": runs,
        "false_alarms": fa,
        "summary": _summary(runs, fa),
        "tuning": dict(ctrl0.provenance["fdi"]),
        "noise_std": list(STUDY_NOISE) if sensors == "study" else None,
        "sensors": study_sensors(0, sensors).as_dict(),
        "sample_time": sample_time,
        "t_final": t_final,
        "parameter_set": params.provenance(),
        "input_limits": [
            [params["Phi_min"], params["Phi_max"]],
            [params["delta_e_min"], params["delta_e_max"]],
        ],
        "series": series,
    }


def _poisson_upper(k: int, level: float = 0.95) -> float:
    """Upper confidence bound on a Poisson mean after ``k`` events (bisection on the CDF)."""
    lo, hi = 0.0, 10.0 + 10.0 * k
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        cdf = sum(math.exp(-mid) * mid**i / math.factorial(i) for i in range(k + 1))
        if cdf > 1.0 - level:
            lo = mid
        else:
            hi = mid
    return hi


def _figure_series(res, ctrl) -> dict:
    derived = ctrl.provenance["fdi"]["derived"]
    out = {"t": np.asarray(res.time)}
    for ci, ch in enumerate(CHANNELS):
        gp = _series(res, f"cusum_pos_{ch}")
        gn = _series(res, f"cusum_neg_{ch}")
        out[f"g_{ch}"] = np.maximum(gp, gn)
        out[f"h_{ch}"] = derived["cusum_threshold_sigmas"][ci]
        for est in ("rls", "kf"):
            out[f"{est}_E_{ch}"] = _series(res, f"{est}_E_{ch}")
            out[f"{est}_b_{ch}"] = _series(res, f"{est}_b_{ch}")
        out[f"u_{ch}"] = np.asarray(res.inputs_commanded[:, ci])
        out[f"a_{ch}"] = np.asarray(res.inputs_applied[:, ci])
    return out


def _summary(runs, fa) -> dict:
    per_class: dict = {}
    for r in runs:
        for ch in r["channels"]:
            k = ch["true_kind"]
            if k == "none":
                continue
            s = per_class.setdefault(
                k,
                {"channels": 0, "detected": 0, "missed": 0, "correct": 0, "delays": [],
                 "err_isolation": [], "err_rls": [], "err_kf": []},
            )  # fmt: skip
            s["channels"] += 1
            # estimate error after convergence: the kind's parameter (E for a loss, b for a
            # bias) from the isolation fit and from each estimator
            true = ch["E_true"] if k == "loss_of_effectiveness" else ch["b_true"]
            q = "E" if k == "loss_of_effectiveness" else "b"
            if k in ("loss_of_effectiveness", "bias") and ch["t_evaluation"] is not None:
                if ch["kind_param"] is not None and ch["correct_isolation"]:
                    s["err_isolation"].append(abs(ch["kind_param"] - true))
                s["err_rls"].append(abs(ch[f"rls_{q}"] - true))
                s["err_kf"].append(abs(ch[f"kf_{q}"] - true))
            s["missed"] += int(ch["missed"])
            s["detected"] += int(not ch["missed"])
            s["correct"] += int(ch["correct_isolation"])
            if ch["detection_delay_s"] is not None:
                s["delays"].append(ch["detection_delay_s"])
    for s in per_class.values():
        d = s.pop("delays")
        s["median_delay_s"] = float(np.median(d)) if d else None
        s["max_delay_s"] = float(np.max(d)) if d else None
        for est in ("isolation", "rls", "kf"):
            e = s.pop(f"err_{est}")
            s[f"median_abs_error_{est}"] = float(np.median(e)) if e else None
    healthy_channel_alarms = sum(
        int(ch["false_alarm"]) for r in runs for ch in r["channels"] if ch["true_kind"] == "none"
    )
    return {
        "per_fault_class": per_class,
        "false_alarms_on_healthy_channels_of_fault_runs": healthy_channel_alarms,
        "false_alarms_per_hour": {k: v["false_alarms_per_hour"] for k, v in fa.items()},
    }


def _plots(folder: Path, doc: dict) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    written = []
    series = doc["series"]
    for case in doc["cases"]:
        key = (case["name"], "afts-smc-fdi")
        if key not in series:
            continue
        s = series[key]
        fig, axes = plt.subplots(3, 2, figsize=(11, 8), sharex=True)
        for ci, ch in enumerate(CHANNELS):
            ax = axes[0, ci]
            ax.semilogy(s["t"], np.maximum(s[f"g_{ch}"], 1e-3), label="CUSUM max(g+, g-)")
            ax.axhline(s[f"h_{ch}"], color="r", ls="--", label="threshold h")
            ax.set_title(f"{case['name']}: {ch} residual [sigmas]")
            ax.legend(fontsize=7)
            ax = axes[1, ci]
            for est in ("rls", "kf"):
                ax.plot(s["t"], s[f"{est}_E_{ch}"], label=f"E_hat {est}")
            e_true = [1.0] * len(s["t"])
            for f in case["faults"]:
                if f["channel"] == ch and f["kind"] == "loss_of_effectiveness":
                    e_true = np.where(s["t"] >= f["t_fault"], f["effectiveness"], 1.0)
                if f["channel"] == ch and f["kind"] in ("stuck", "float"):
                    e_true = np.where(s["t"] >= f["t_fault"], 0.0, 1.0)
            ax.plot(s["t"], e_true, "k:", label="E true")
            ax.set_ylabel("effectiveness [-]")
            ax.legend(fontsize=7)
            ax = axes[2, ci]
            ax.plot(s["t"], s[f"u_{ch}"], label="commanded")
            ax.plot(s["t"], s[f"a_{ch}"], label="applied (truth)")
            est_applied = s[f"kf_E_{ch}"] * s[f"u_{ch}"] + s[f"kf_b_{ch}"]
            ax.plot(s["t"], est_applied, "--", label="E_hat u + b_hat (kf)")
            lo, hi = doc["input_limits"][ci]
            pad = 0.1 * (hi - lo)
            ax.set_ylim(lo - pad, hi + pad)  # a diverged run's commands would hide the rest
            ax.set_ylabel(f"{ch} [{'-' if ci == 0 else 'rad'}]")
            ax.set_xlabel("t [s]")
            ax.legend(fontsize=7)
        fig.tight_layout()
        name = f"fdi_{case['name']}.png"
        fig.savefig(folder / name, dpi=90)
        plt.close(fig)
        written.append(name)
    # detection delays
    fig, ax = plt.subplots(figsize=(9, 4))
    labels, delays = [], []
    for r in doc["runs"]:
        for ch in r["channels"]:
            if ch["true_kind"] != "none":
                labels.append(f"{r['case']}/{ch['channel']}/{r['controller']}")
                d = ch["detection_delay_s"]
                delays.append(np.nan if d is None else d)
    ax.barh(range(len(delays)), np.nan_to_num(np.asarray(delays), nan=0.0))
    ax.set_yticks(range(len(labels)), labels, fontsize=5)
    ax.set_xscale("symlog", linthresh=0.01)
    ax.set_xlabel("detection delay [s] (0 bar with no alarm: missed)")
    fig.tight_layout()
    fig.savefig(folder / "detection_delays.png", dpi=90)
    plt.close(fig)
    written.append("detection_delays.png")
    return written


def _fmt(v, spec=".3g"):
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return "nan" if math.isnan(v) else format(v, spec)
    return str(v)


def _report(doc: dict, figures: list[str], command: str) -> str:
    lines = [
        "# Fault detection, isolation and estimation; passive against active FTC",
        "",
        f"Command: `{command}`",
        "",
        f"Sensors: `{doc['sensors']['name']}` through the engine's sensor block, seeded per "
        f"run ({json.dumps(doc['sensors']['channels'])}; unmeasured: "
        f"{doc['sensors']['unmeasured'] or 'none'}); statistics from seeded runs of "
        "`fahvctl.simulate_many` (thread backend), not the campaign machinery.",
        "",
        f"Derived tuning: {json.dumps(doc['tuning']['derived'])}",
        "",
        "## Metrics table",
        "",
        "| case | controller | ok | channel | true kind | delay [s] | isolated | "
        "correct | E_hat kf (true) | applied err kf | RMS e_V [ft/s] | RMS e_h [ft] |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in doc["runs"]:
        tr = r["tracking_after_fault"]
        for ch in r["channels"]:
            if ch["true_kind"] == "none" and not ch["alarm"]:
                continue
            lines.append(
                f"| {r['case']} | {r['controller']} | {_fmt(r['success'])} | {ch['channel']} "
                f"| {ch['true_kind']} | {_fmt(ch['detection_delay_s'])} | "
                f"{ch['isolated_kind']} | {_fmt(ch['correct_isolation'])} | "
                f"{_fmt(ch['kf_E'])} ({_fmt(ch['E_true'])}) | "
                f"{_fmt(ch['kf_applied_error'])} | {_fmt(tr['rms_e_V'])} | "
                f"{_fmt(tr['rms_e_h'])} |"
            )
    lines += ["", "## Per fault class", ""]
    lines += [
        f"Estimate errors: |E_hat - E| for a loss, |b_hat - b| for a bias, "
        f"{EVALUATION_DELAY:g} s after the onset (medians over the runs that got there).",
        "",
        "| class | channels | detected | missed | correct isolation | median delay [s] | "
        "max delay [s] | error isolation fit | error RLS | error KF |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k, s in doc["summary"]["per_fault_class"].items():
        lines.append(
            f"| {k} | {s['channels']} | {s['detected']} | {s['missed']} | {s['correct']} | "
            f"{_fmt(s['median_delay_s'])} | {_fmt(s['max_delay_s'])} | "
            f"{_fmt(s['median_abs_error_isolation'])} | {_fmt(s['median_abs_error_rls'])} | "
            f"{_fmt(s['median_abs_error_kf'])} |"
        )
    lines += ["", "## False alarms (fault-free seeded runs)", ""]
    for label, fa in doc["false_alarms"].items():
        lines.append(
            f"- {label}: {fa['alarms']} alarms in {fa['runs']} runs, {fa['hours']:.2f} h of "
            f"flight: {_fmt(fa['false_alarms_per_hour'])} per hour, 95 % upper bound "
            f"{_fmt(fa['false_alarms_per_hour_upper95'])} per hour (design target "
            f"{doc['tuning']['tuning']['false_alarms_per_hour']} per hour per channel; "
            "this many hours cannot confirm a rate that low, only bound it). Largest CUSUM "
            f"statistic / threshold (Phi_c, delta_e): {_fmt(fa['max_g_over_h'][0])}, "
            f"{_fmt(fa['max_g_over_h'][1])}; measured residual std [designed sigmas]: "
            f"{_fmt(fa['z_std'][0])}, {_fmt(fa['z_std'][1])}."
        )
    lines.append(
        "- Alarms on healthy channels of the fault runs: "
        f"{doc['summary']['false_alarms_on_healthy_channels_of_fault_runs']}."
    )
    lines += ["", "## What held, and what is not identifiable", ""]
    lines += _claims(doc)
    lines += ["", "## Figures", ""]
    lines += [f"- `{f}`" for f in figures]
    return "\n".join(lines) + "\n"


def _case_finding(doc: dict, case: dict) -> str:
    """One sentence from the runs of ``case``: detection, isolation, completion."""
    runs = [r for r in doc["runs"] if r["case"] == case["name"]]
    faulted = [ch for r in runs for ch in r["channels"] if ch["true_kind"] != "none"]
    detected = [ch for ch in faulted if not ch["missed"]]
    correct = [ch for ch in faulted if ch["correct_isolation"]]
    ambiguous = [ch for ch in faulted if ch["isolated_kind"] in ("ambiguous", "pending")]
    delays = [ch["detection_delay_s"] for ch in detected if ch["detection_delay_s"] is not None]
    done = sum(r["success"] for r in runs)
    text = (
        f"detected on {len(detected)}/{len(faulted)} faulted channels"
        + (f" (median delay {np.median(delays):.3g} s)" if delays else "")
        + f", isolated correctly on {len(correct)}/{len(faulted)}"
        + (f" ({len(ambiguous)} ambiguous or pending)" if ambiguous else "")
        + f"; {done}/{len(runs)} runs completed the horizon."
    )
    if case["identifiable"].startswith("NOT") and detected:
        text += (
            " The statement made beforehand did NOT hold under sensor noise: the law's "
            "reaction to the noise moves the command off the stuck value, and the stuck "
            "surface is then seen (noise-free, it is not: tests/test_fdi.py). The stuck "
            "elevator also destabilizes the vehicle even in steady cruise."
        )
    return text


def _claims(doc: dict) -> list[str]:
    out = []
    for case in doc["cases"]:
        out.append(f"- **{case['name']}** ({case['description']}). Stated beforehand: "
                   f"{case['identifiable']}. Found: {_case_finding(doc, case)}")  # fmt: skip
        for r in doc["runs"]:
            if r["case"] != case["name"]:
                continue
            parts = []
            for ch in r["channels"]:
                if ch["true_kind"] == "none" and not ch["alarm"]:
                    continue
                parts.append(
                    f"{ch['channel']}: alarm {_fmt(ch['alarm'])}, isolated "
                    f"{ch['isolated_kind']} (true {ch['true_kind']})"
                )
            out.append(f"  - {r['controller']}: {'; '.join(parts) or 'no alarm'}; "
                       f"run {r['message']}")  # fmt: skip
    out.append("- Passive against active, tracking after the fault onset (RMS):")
    better = {}
    for case in doc["cases"]:
        for base in ("afts-smc", "afts-smc-trim", "lqr"):
            rp = [r for r in doc["runs"] if r["case"] == case["name"] and r["controller"] ==
                  f"{base}-fdi"]  # fmt: skip
            ra = [r for r in doc["runs"] if r["case"] == case["name"] and r["controller"] ==
                  f"{base}-ftc"]  # fmt: skip
            if not (rp and ra):
                continue
            tp_, ta = rp[0]["tracking_after_fault"], ra[0]["tracking_after_fault"]
            out.append(
                f"  - {case['name']} / {base}: e_h passive {_fmt(tp_['rms_e_h'])} ft, active "
                f"{_fmt(ta['rms_e_h'])} ft; e_V passive {_fmt(tp_['rms_e_V'])}, active "
                f"{_fmt(ta['rms_e_V'])} ft/s (passive {'ok' if rp[0]['success'] else 'FAILED'}"
                f", active {'ok' if ra[0]['success'] else 'FAILED'})"
            )
            if rp[0]["success"] and ra[0]["success"] and tp_["rms_e_h"] and ta["rms_e_h"]:
                ratio = ta["rms_e_h"] / tp_["rms_e_h"]
                better.setdefault(base, []).append(ratio)
    for base, ratios in better.items():
        out.append(
            f"- {base}: active / passive RMS e_h over the {len(ratios)} cases both completed: "
            f"median {np.median(ratios):.3g}, range [{min(ratios):.3g}, {max(ratios):.3g}]."
        )
    return out


def write_study(folder: str | Path, doc: dict, command: str, options: dict) -> dict:
    """Write ``metrics.json``, ``metrics.csv``, the figures and ``report.md`` into ``folder``.

    Returns
    -------
    dict
        The document as written to ``metrics.json`` (without the time series).
    """
    from fahvctl.studies.report import provenance

    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    figures = _plots(folder, doc)
    out = {k: v for k, v in doc.items() if k != "series"}
    out["provenance"] = provenance({"parameter_set": doc["parameter_set"],
                                    "design_files": ["wang2013", "lqr"]}, options)  # fmt: skip
    out["figures"] = figures
    from fahvctl.provenance import jsonable

    (folder / "metrics.json").write_text(json.dumps(jsonable(out), indent=2) + "\n")
    with open(folder / "metrics.csv", "w", newline="") as fh:
        w = csv.writer(fh)
        head = ["case", "controller", "success", "channel", "true_kind", "t_fault", "t_alarm",
                "detection_delay_s", "isolated_kind", "correct_isolation", "false_alarm",
                "rls_E", "rls_b", "kf_E", "kf_b", "E_true", "b_true", "rls_applied_error",
                "kf_applied_error", "rms_e_V", "rms_e_h"]  # fmt: skip
        w.writerow(head)
        for r in doc["runs"]:
            for ch in r["channels"]:
                vals = {**ch, "case": r["case"], "controller": r["controller"],
                        "success": r["success"], **r["tracking_after_fault"]}  # fmt: skip
                w.writerow([vals.get(k) for k in head])
    (folder / "report.md").write_text(_report(doc, figures, command))
    return out
