"""The seed study (Wang et al. 2013, Section 4) and the sample-time study: computation only.

A :class:`StudyCase` is one closed-loop run: a scenario (the experiment, shipped as data:
``seed-fault`` and ``seed-fault-rigid``) and a controller from the registry.
:func:`run_case` trims, builds the controller, runs the sampled-data engine and checks the
paper's claims (docs/seed-errata.md s7) with stated criteria. Presentation lives
in :mod:`fahvctl.studies.plots` and :mod:`fahvctl.studies.report`.
"""

from __future__ import annotations

import dataclasses
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from types import MappingProxyType

import numpy as np

from fahvctl.designs.registry import create
from fahvctl.designs.smc_design import Design, load_design
from fahvctl.model.parameters import VehicleParameters
from fahvctl.model.trim import TrimPoint, trim
from fahvctl.sim.engine import simulate
from fahvctl.sim.metrics import summarize
from fahvctl.sim.pickling import reduce_frozen
from fahvctl.sim.results import SimulationResult
from fahvctl.studies.scenarios import PREFILTERS, Scenario, load_scenario

__all__ = [
    "PREFILTERS",
    "StudyCase",
    "seed_case",
    "Claim",
    "CaseResult",
    "run_case",
    "check_claims",
    "seed_cases",
    "regularization_cases",
    "sample_time_cases",
    "sample_time_table",
    "model_tag",
]


@dataclasses.dataclass(frozen=True, kw_only=True)
class StudyCase:
    """One run of a study: a scenario (the experiment, as data) and a controller to fly in it.

    Attributes
    ----------
    label : str
        Short name (file names, legends).
    scenario : Scenario
        The experiment: truth model, flight condition, manoeuvre, prefilter, faults, horizon
        and sampling (:mod:`fahvctl.studies.scenarios`).
    controller : str
        Registry name or ``module:function`` spec (:mod:`fahvctl.designs.registry`).
    design : str
        The controller's design file (name or path).
    options : Mapping
        The controller's options (for the seed's SMC: ``chain_offset``, ``s_regularization``,
        ``adapt``).

    The read-only properties below describe the case for the report and figures; they are the
    scenario's values (or the controller's options), never a second copy.
    """

    label: str
    scenario: Scenario
    controller: str = "afts-smc"
    design: str = "wang2013"
    options: Mapping = dataclasses.field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self):
        object.__setattr__(self, "options", MappingProxyType(dict(self.options)))

    def __reduce__(self):
        return reduce_frozen(self)

    # --- the scenario's values ----------------------------------------------------------
    model = property(lambda self: self.scenario.model, doc="Truth-model parameter set.")
    velocity = property(lambda self: self.scenario.velocity, doc="Trim airspeed [ft/s].")
    altitude = property(lambda self: self.scenario.altitude, doc="Trim altitude [ft].")
    delta_velocity = property(lambda self: self.scenario.delta_velocity, doc="[ft/s]")
    delta_altitude = property(lambda self: self.scenario.delta_altitude, doc="[ft]")
    t_final = property(lambda self: self.scenario.t_final, doc="Horizon [s].")
    sample_time = property(lambda self: self.scenario.sample_time, doc="Control period [s].")
    record_every = property(lambda self: self.scenario.record_every, doc="Decimation.")
    prefilter = property(lambda self: self.scenario.prefilter, doc="Reference generator.")
    effectiveness = property(lambda self: self.scenario.effectiveness, doc="E per channel.")
    fault_location = property(lambda self: self.scenario.fault_location, doc="Fault location.")

    @property
    def t_fault(self) -> float:
        """Earliest fault onset [s] (inf without a fault)."""
        t = self.scenario.t_fault
        return math.inf if t is None else t

    @property
    def true_effectiveness(self) -> float:
        """E_min of the loss-of-effectiveness faults (1 when healthy)."""
        e = self.scenario.true_effectiveness
        return 1.0 if e is None else float(e)

    # --- the controller's options -------------------------------------------------------
    chain_offset = property(lambda self: self.options.get("chain_offset", "none"))
    s_regularization = property(lambda self: self.options.get("s_regularization"))
    adapt = property(lambda self: self.options.get("adapt", True))

    def as_dict(self) -> dict:
        """JSON-ready description."""
        return {
            "label": self.label,
            "controller": self.controller,
            "design": self.design,
            "options": dict(self.options),
            "scenario": self.scenario.as_dict(),
        }


def seed_case(
    label: str,
    *,
    model: str = "flexible",
    design: str = "wang2013",
    chain_offset: str = "none",
    s_regularization: float | None = None,
    adapt: bool = True,
    t_final: float | None = None,
    sample_time: float | None = None,
    prefilter: str | None = None,
    fault_location: str | None = None,
) -> StudyCase:
    """A run of the seed's SMC in the seed scenario (``seed-fault``), with changes.

    Parameters
    ----------
    label : str
        Case name.
    model : str, optional
        Truth model; ``"parker2007-rigid"`` takes the shipped ``seed-fault-rigid`` scenario,
        any other name or path the ``seed-fault`` scenario with that model.
    design : str, optional
        SMC design file.
    chain_offset, s_regularization, adapt : optional
        The SMC's options (:func:`fahvctl.designs.smc.smc_controller`).
    t_final, sample_time : float, optional
        Overrides of the scenario's horizon and control period [s].
    prefilter, fault_location : str, optional
        Overrides of the scenario's prefilter and fault location.

    Returns
    -------
    StudyCase

    Examples
    --------
    >>> case = seed_case("flex", t_final=10.0)
    >>> case.scenario.name, case.t_final, case.true_effectiveness
    ('seed-fault', 10.0, 0.7)
    """
    base = "seed-fault-rigid" if model == "parker2007-rigid" else "seed-fault"
    scenario = load_scenario(base)
    changes = {"model": model}
    for key, value in (
        ("t_final", t_final),
        ("sample_time", sample_time),
        ("prefilter", prefilter),
    ):
        if value is not None:
            changes[key] = value
    scenario = dataclasses.replace(scenario, **changes)
    if fault_location is not None:
        scenario = scenario.with_fault_location(fault_location)
    options = {"chain_offset": chain_offset, "adapt": adapt}
    if s_regularization is not None:
        options["s_regularization"] = float(s_regularization)
    return StudyCase(
        label=label, scenario=scenario, controller="afts-smc", design=design, options=options
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class Claim:
    """One of the paper's claims, checked with a stated criterion."""

    name: str
    holds: bool
    criterion: str
    evidence: str

    def as_dict(self) -> dict:
        """JSON-ready."""
        return dataclasses.asdict(self)


@dataclasses.dataclass(frozen=True, kw_only=True)
class CaseResult:
    """A finished case: the run, its metrics and the checked claims."""

    case: StudyCase
    params: VehicleParameters
    design: Design
    trim_point: TrimPoint
    result: SimulationResult
    metrics: dict
    claims: tuple[Claim, ...]
    wall_time: float

    def summary(self) -> dict:
        """JSON-ready summary (metrics, claims, provenance)."""
        return {
            "case": self.case.as_dict(),
            "success": self.result.success,
            "message": self.result.message,
            "trim": self.trim_point.as_dict(),
            "metrics": self.metrics,
            "claims": [c.as_dict() for c in self.claims],
            "provenance": dict(self.result.provenance),
            "wall_time_s": self.wall_time,
        }


def run_case(case: StudyCase) -> CaseResult:
    """Trim, build the controller from the registry, simulate and check the claims.

    Raises
    ------
    fahvctl.errors.ResultFailure
        When the trim fails (nothing to simulate).
    """
    from fahvctl.errors import ResultFailure

    scenario = case.scenario
    params = scenario.truth_parameters()
    design = load_design(case.design)
    tp = trim(scenario.velocity, scenario.altitude, 0.0, params)
    if not tp.success:
        raise ResultFailure(f"case {case.label}: {tp.message}")
    ctrl = create(case.controller, tp, design=design, **case.options)
    t0 = time.perf_counter()
    res = simulate(
        params,
        ctrl,
        scenario.reference(),
        x0=tp,
        t_final=scenario.t_final,
        sample_time=scenario.sample_time,
        actuator=scenario.actuator(params),
        sensors=scenario.sensors,
        record_every=scenario.record_every,
    )
    wall = time.perf_counter() - t0
    faulty = case.true_effectiveness < 1.0
    metrics = summarize(
        res,
        t_fault=case.t_fault if faulty else None,
        true_effectiveness=case.true_effectiveness if faulty else None,
    )
    return CaseResult(
        case=case,
        params=params,
        design=design,
        trim_point=tp,
        result=res,
        metrics=metrics,
        claims=check_claims(res, case, tp),
        wall_time=wall,
    )


# Criteria for the paper's claims (docs/seed-errata.md s7). Stated here, once.
CONVERGENCE_BANDS = (1.0, 10.0)
"""|V - V_cmd| [ft/s] and |h - h_cmd| [ft] at the end: 1 % of the seed's steps."""
SETTLE_WINDOW = 20.0
"""Final window [s] over which "converges" and "settles to a constant" are judged."""
CONSTANT_TOLERANCE = 0.01
"""Relative peak-to-peak variation over :data:`SETTLE_WINDOW` that counts as constant."""


def _window(res: SimulationResult, t_from: float):
    return np.asarray(res.time) >= t_from


def check_claims(res: SimulationResult, case: StudyCase, tp: TrimPoint) -> tuple[Claim, ...]:
    """Check the paper's claims on one run, each with its criterion and the evidence.

    Parameters
    ----------
    res : SimulationResult
        The run.
    case : StudyCase
        Its configuration (commands, fault time).
    tp : TrimPoint
        The initial trim.

    Returns
    -------
    tuple of Claim
    """
    t = np.asarray(res.time)
    t_end = float(t[-1]) if t.size else 0.0
    claims = []
    full = res.success and t_end >= case.t_final - 1e-9
    v_cmd = tp.velocity + case.delta_velocity
    h_cmd = tp.altitude + case.delta_altitude
    if t.size:
        ev = float(res["V"][-1] - v_cmd)
        eh = float(res["h"][-1] - h_cmd)
    else:
        ev = eh = math.nan
    ok = full and abs(ev) <= CONVERGENCE_BANDS[0] and abs(eh) <= CONVERGENCE_BANDS[1]
    claims.append(
        Claim(
            name="V and h converge to the commands",
            holds=bool(ok),
            criterion=(
                f"run completes and at t_final |V - V_cmd| <= {CONVERGENCE_BANDS[0]:g} ft/s, "
                f"|h - h_cmd| <= {CONVERGENCE_BANDS[1]:g} ft (1 % of the steps)"
            ),
            evidence=(
                f"{res.message}; final V - V_cmd = {ev:+.3f} ft/s, h - h_cmd = {eh:+.3f} ft"
            ),
        )
    )
    faulty = case.true_effectiveness < 1.0 and t_end > case.t_fault
    if faulty and "s_V" in res:
        pre = t < case.t_fault
        post = t >= case.t_fault
        parts = []
        ok = full
        for name in ("s_V", "s_h"):
            s = np.asarray(res[name])
            peak_pre = float(np.max(np.abs(s[pre]))) if pre.any() else math.nan
            peak_post = float(np.max(np.abs(s[post])))
            ok = ok and peak_post <= peak_pre
            parts.append(f"{name}: peak {peak_post:.3g} after the fault vs {peak_pre:.3g} before")
        claims.append(
            Claim(
                name="s_V and s_h show only small oscillations after the fault",
                holds=bool(ok),
                criterion=(
                    "after the fault each |s| stays below its peak of the manoeuvre before "
                    "the fault (the reaching/tracking phase)"
                ),
                evidence="; ".join(parts),
            )
        )
    if "v_hat" in res and t_end > SETTLE_WINDOW:
        v = np.asarray(res["v_hat"])
        last = _window(res, t_end - SETTLE_WINDOW)
        change = float(v[-1] - v[last][0])
        rel = abs(change) / max(abs(float(v[-1])), 1e-12)
        claims.append(
            Claim(
                name="v_hat converges",
                holds=bool(full and rel <= CONSTANT_TOLERANCE),
                criterion=(
                    f"v_hat changes by at most {CONSTANT_TOLERANCE:.0%} over the last "
                    f"{SETTLE_WINDOW:g} s"
                ),
                evidence=f"v_hat(end) = {float(v[-1]):.4g}, change over the window {change:+.3g}",
            )
        )
    if t_end > SETTLE_WINDOW:
        last = _window(res, t_end - SETTLE_WINDOW)
        parts = []
        ok = full
        for name in ("eta1", "eta2", "eta3"):
            eta = np.asarray(res[name])[last]
            span = float(eta.max() - eta.min())
            scale = max(abs(float(eta.mean())), 1e-6)
            ok = ok and span <= CONSTANT_TOLERANCE * scale
            parts.append(f"{name} = {float(eta.mean()):.4g} (peak-to-peak {span:.2g})")
        claims.append(
            Claim(
                name="the flexible states settle to constants",
                holds=bool(ok),
                criterion=(
                    f"each eta_i varies by at most {CONSTANT_TOLERANCE:.0%} of its mean over "
                    f"the last {SETTLE_WINDOW:g} s"
                ),
                evidence="; ".join(parts),
            )
        )
    if faulty and "theta_hat" in res:
        th = float(np.asarray(res["theta_hat"])[-1])
        theta = 1.0 / case.true_effectiveness
        claims.append(
            Claim(
                name="theta_hat estimates theta = 1/(1 - mu) (the paper reads theta_hat ~ 3)",
                holds=bool(full and abs(th - theta) <= 0.1 * theta),
                criterion=f"final theta_hat within 10 % of the true theta = {theta:.4f}",
                evidence=(
                    f"theta_hat(end) = {th:.4g}, implying E = 1/theta_hat = {1.0 / th:.4g} "
                    f"against the true E_min = {case.true_effectiveness:g}"
                ),
            )
        )
    return tuple(claims)


def _progress(i: int, n: int, case: StudyCase, seconds: float, result) -> None:
    status = "ok" if result.success else f"STOPPED: {result.message}"
    print(f"[{i}/{n}] {case.label}: {seconds:.2f} s wall, {status}", file=sys.stderr)


def run_cases(
    cases: Sequence[StudyCase], *, progress: Callable | None = _progress
) -> list[CaseResult]:
    """Run cases in order, reporting progress; a diverging run is kept, never raised."""
    out = []
    for i, case in enumerate(cases, start=1):
        cr = run_case(case)
        if progress is not None:
            progress(i, len(cases), case, cr.wall_time, cr.result)
        out.append(cr)
    return out


def seed_cases(
    *,
    model: str = "flexible",
    design: str = "wang2013",
    t_final: float = 200.0,
    sample_time: float = 1e-3,
    prefilter: str = "second-order",
    fault_location: str = "actuator",
    other_model: str | None = "parker2007-rigid",
) -> list[StudyCase]:
    """The seed study's cases: the paper's law on the chosen model (first, the headline),
    the calibrated-chain variant, and both again on the other model (the scenarios
    :data:`~fahvctl.studies.scenarios.SEED_SCENARIOS`)."""
    common = {
        "design": design,
        "t_final": t_final,
        "sample_time": sample_time,
        "prefilter": prefilter,
        "fault_location": fault_location,
    }
    models = [model] + ([other_model] if other_model and other_model != model else [])
    cases = []
    for m in models:
        tag = model_tag(m)
        cases.append(seed_case(f"{tag}-paper", model=m, chain_offset="none", **common))
        cases.append(seed_case(f"{tag}-calibrated", model=m, chain_offset="trim", **common))
    return cases


def regularization_cases(base: StudyCase, values=(1e-3, 0.1, 1.0, 3.0, 10.0, 30.0)):
    """Variants of ``base`` over the s/||s|| regularization epsilon."""
    return [
        dataclasses.replace(
            base,
            label=f"{base.label}-eps{v:g}",
            options={**base.options, "s_regularization": float(v)},
        )
        for v in values
    ]


def sample_time_cases(base: StudyCase, sample_times=(4e-3, 2e-3, 1e-3, 5e-4)):
    """Variants of ``base`` over the controller sample time [s] (every sample recorded)."""
    return [
        dataclasses.replace(
            base,
            label=f"{base.label}-T{1e3 * T:g}ms",
            scenario=dataclasses.replace(base.scenario, sample_time=float(T), record_every=1),
        )
        for T in sample_times
    ]


CHATTER_ON_LIMIT = 0.01
"""Fraction of samples with the elevator on a limit above which a run is chattering."""
CHATTER_ELEVATOR_RATE = math.radians(10.0)
"""Elevator total variation [rad/s] above which a run is chattering (10 deg/s: a sampled
sliding mode at rest varies by well under 1 deg/s here; a boundary-layer limit cycle by
thousands)."""


def sample_time_table(results: Sequence[CaseResult], window: float = 50.0) -> list[dict]:
    """Residual tracking error, sliding variables and chattering against the sample time.

    Every quantity is taken over the last ``window`` seconds (after the fault transient).
    """
    rows = []
    for cr in results:
        res = cr.result
        t = np.asarray(res.time)
        row = {"label": cr.case.label, "sample_time_s": cr.case.sample_time}
        row["variant"] = cr.case.label.rsplit("-T", 1)[0]
        row["success"] = bool(res.success)
        if res.success and t.size:
            w = t >= t[-1] - window
            de = np.asarray(res["delta_e"])[w]
            lo, hi = cr.params["delta_e_min"], cr.params["delta_e_max"]
            on_limit = float(np.mean((de <= lo + 1e-12) | (de >= hi - 1e-12)))
            row["fraction_on_elevator_limit"] = on_limit
            for sig, ref in (("V", "V_d"), ("h", "h_d")):
                e = np.asarray(res[sig])[w] - np.asarray(res[ref])[w]
                row[f"rms_e_{sig}"] = float(np.sqrt(np.mean(e * e)))
            for name in ("s_V", "s_h"):
                s = np.asarray(res[name])[w]
                row[f"rms_{name}"] = float(np.sqrt(np.mean((s - s.mean()) ** 2)))
                row[f"mean_{name}"] = float(s.mean())
            tw = t[w]
            for name in ("Phi_c", "delta_e"):
                u = np.asarray(res[name])[w]
                row[f"chattering_{name}_per_s"] = float(
                    np.sum(np.abs(np.diff(u))) / max(tw[-1] - tw[0], 1e-12)
                )
            row["chattering_regime"] = bool(
                on_limit > CHATTER_ON_LIMIT
                or row["chattering_delta_e_per_s"] > CHATTER_ELEVATOR_RATE
            )
        rows.append(row)
    return rows


def model_tag(model: str) -> str:
    """Short label of a parameter set for case names (``parker2007-rigid`` -> ``rigid``)."""
    name = str(model)
    if name.endswith(".toml"):
        from pathlib import Path

        name = Path(name).stem
    return {"parker2007-rigid": "rigid"}.get(name, name)
