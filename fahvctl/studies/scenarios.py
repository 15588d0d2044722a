"""Comparison scenarios as data: TOML files in ``fahvctl/studies/data/``.

A scenario is one experiment as data, the single experiment concept of fahvctl: the truth
model, the flight condition, the manoeuvre and its prefilter, the horizon, the sampling and
the faults. The comparison runs every controller in each scenario; the seed study runs the
seed's controller in its own scenarios (``seed-fault``, ``seed-fault-rigid``) and checks the
paper's claims.

A scenario file has ``[meta]`` (name, description), ``[maneuver]`` (the truth ``model``, the
initial level trim, the prefiltered V and h steps, the prefilter's ``omega`` and ``zeta``,
optionally ``prefilter = "second-order"`` or ``"fifth-order"``, and the duration ``t_final``),
an optional ``[simulation]`` table (``sample_time`` [s], ``record_every``), an optional
``[uncertainty]`` table of signed percentages applied to the truth model's coefficients (the
controllers are designed on the nominal set), and optional ``[[faults]]`` entries (channel
``"Phi_c"``, ``"delta_e"`` or ``"both"``, and the fields of
:class:`fahvctl.sim.actuators.Fault`, ``location`` included). Errors are
:class:`fahvctl.errors.InputError` naming the file and the key.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
import tomllib
from pathlib import Path
from types import MappingProxyType

from fahvctl.errors import InputError
from fahvctl.model.parameters import VehicleParameters, load_parameters
from fahvctl.sim.actuators import FAULT_KINDS, Actuator, Fault, healthy_actuator
from fahvctl.sim.references import Reference, prefilter_reference, smooth_prefilter_reference

__all__ = [
    "SCENARIO_DIR",
    "PREFILTERS",
    "COMPARISON_SCENARIOS",
    "SEED_SCENARIOS",
    "Scenario",
    "builtin_scenarios",
    "load_scenario",
]

SCENARIO_DIR = Path(__file__).resolve().parent / "data"
"""Folder of the built-in scenario files."""

_MANEUVER = {
    "model": str,
    "velocity": float,
    "altitude": float,
    "delta_velocity": float,
    "delta_altitude": float,
    "omega": float,
    "zeta": float,
    "t_final": float,
}
_FAULT_KEYS = ("channel", "kind", "t_fault", "effectiveness", "bias", "duration", "location")
PREFILTERS = ("second-order", "fifth-order")
"""Reference generators: the seed's second-order filter, or the smoother fifth-order one."""
_SIMULATION = {"sample_time": float, "record_every": int}
_CHANNELS = ("Phi_c", "delta_e", "both")


@dataclasses.dataclass(frozen=True, kw_only=True)
class Scenario:
    """One comparison scenario.

    Attributes
    ----------
    name, description : str
    model : str
        Nominal parameter set (built-in name or path) the controllers are designed on.
    velocity, altitude : float
        Initial level trim [ft/s, ft].
    delta_velocity, delta_altitude : float
        Steps through the prefilter [ft/s, ft].
    omega, zeta : float
        Prefilter natural frequency [rad/s] and damping [-].
    t_final : float
        Duration [s].
    prefilter : str
        One of :data:`PREFILTERS`.
    sample_time : float
        Controller period [s].
    record_every : int
        Decimation of the recorded samples.
    uncertainty : Mapping[str, float]
        Signed percent change of each truth-model coefficient.
    faults : tuple of (str, Fault)
        ``(channel, fault)`` pairs.
    origin, sha256 : str
        File read and its digest.
    """

    name: str
    description: str
    model: str
    velocity: float
    altitude: float
    delta_velocity: float
    delta_altitude: float
    omega: float
    zeta: float
    t_final: float
    prefilter: str = "second-order"
    sample_time: float = 1e-3
    record_every: int = 10
    uncertainty: MappingProxyType = dataclasses.field(default_factory=lambda: MappingProxyType({}))
    faults: tuple = ()
    origin: str = ""
    sha256: str = ""

    def nominal_parameters(self) -> VehicleParameters:
        """The parameter set the controllers are designed on."""
        return load_parameters(self.model)

    def truth_parameters(self) -> VehicleParameters:
        """The simulated plant: the nominal set with the uncertainty applied."""
        base = self.nominal_parameters()
        if not self.uncertainty:
            return base
        return base.with_values(
            **{k: base[k] * (1.0 + pct / 100.0) for k, pct in self.uncertainty.items()}
        )

    def __post_init__(self):
        if self.prefilter not in PREFILTERS:
            raise ValueError(f"prefilter must be one of {PREFILTERS}, not {self.prefilter!r}")
        if not self.t_final > 0 or not self.sample_time > 0:
            raise ValueError("t_final and sample_time must be positive")
        if int(self.record_every) != self.record_every or self.record_every < 1:
            raise ValueError("record_every must be a positive integer")

    def reference(self) -> Reference:
        """The prefiltered V and h reference (:data:`PREFILTERS`)."""
        make = (
            smooth_prefilter_reference if self.prefilter == "fifth-order" else prefilter_reference
        )
        return make(
            self.velocity,
            self.altitude,
            delta_velocity=self.delta_velocity,
            delta_altitude=self.delta_altitude,
            omega=self.omega,
            zeta=self.zeta,
        )

    def actuator(self, params: VehicleParameters) -> Actuator:
        """Saturation at ``params``' limits plus this scenario's faults."""
        act = healthy_actuator(params)
        for channel, fault in self.faults:
            names = ("Phi_c", "delta_e") if channel == "both" else (channel,)
            for n in names:
                act = dataclasses.replace(
                    act, **{n: dataclasses.replace(getattr(act, n), fault=fault)}
                )
        return act

    @property
    def t_fault(self) -> float | None:
        """Earliest fault onset [s], or None."""
        return min((f.t_fault for _, f in self.faults), default=None)

    @property
    def true_effectiveness(self) -> float | None:
        """Smallest loss-of-effectiveness level, or None."""
        levels = [f.effectiveness for _, f in self.faults if f.kind == "loss_of_effectiveness"]
        return min(levels) if levels else None

    @property
    def effectiveness(self) -> tuple[float, float]:
        """Loss-of-effectiveness level of ``(Phi_c, delta_e)`` after the fault (1: none)."""
        levels = [1.0, 1.0]
        for channel, f in self.faults:
            if f.kind != "loss_of_effectiveness":
                continue
            for i, name in enumerate(("Phi_c", "delta_e")):
                if channel in (name, "both"):
                    levels[i] = min(levels[i], f.effectiveness)
        return (levels[0], levels[1])

    @property
    def fault_location(self) -> str:
        """Where the faults act: ``"actuator"`` or ``"virtual_input"`` (``"actuator"`` when
        there is no fault)."""
        return self.faults[0][1].location if self.faults else "actuator"

    def with_fault_location(self, location: str) -> Scenario:
        """The same scenario with every fault acting at ``location``."""
        faults = tuple((c, dataclasses.replace(f, location=location)) for c, f in self.faults)
        return dataclasses.replace(self, faults=faults)

    def as_dict(self) -> dict:
        """JSON-ready description."""
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["uncertainty"] = dict(self.uncertainty)
        d["faults"] = [{"channel": c, **f.as_dict()} for c, f in self.faults]
        return d


COMPARISON_SCENARIOS = (
    "nominal",
    "seed-fault",
    "elevator-loe",
    "elevator-stuck",
    "elevator-bias",
    "aero-uncertainty",
    "large-maneuver",
)
"""The comparative study's default scenarios, in study order."""

SEED_SCENARIOS = ("seed-fault", "seed-fault-rigid")
"""The seed study's scenarios: the paper's manoeuvre and fault on the flexible and rigid sets."""


def builtin_scenarios() -> tuple[str, ...]:
    """Names of every built-in scenario: the comparison's in study order, then the rest."""
    found = {p.stem for p in SCENARIO_DIR.glob("*.toml")}
    order = COMPARISON_SCENARIOS + SEED_SCENARIOS
    return tuple(n for n in order if n in found) + tuple(sorted(found - set(order)))


def _err(path, key, problem) -> InputError:
    return InputError(" ".join(f"{path}: {key}: {problem}".split()))


def _number(path, key, raw) -> float:
    if isinstance(raw, bool) or not isinstance(raw, int | float) or not math.isfinite(raw):
        raise _err(path, key, f"expected a finite number, got {raw!r}")
    return float(raw)


def load_scenario(source: str | Path) -> Scenario:
    """Load a scenario by built-in name or path.

    Raises
    ------
    fahvctl.errors.InputError
        Unknown name, unreadable or malformed file, missing or bad key.

    Examples
    --------
    >>> s = load_scenario("seed-fault")
    >>> s.t_fault, s.true_effectiveness
    (100.0, 0.7)
    """
    path = Path(source)
    if path.suffix != ".toml":
        path = SCENARIO_DIR / f"{source}.toml"
        if not path.exists():
            raise InputError(
                f"unknown scenario {source!r}; built-in: {', '.join(builtin_scenarios())}"
            )
    try:
        raw = path.read_bytes()
        data = tomllib.loads(raw.decode("utf-8"))
    except OSError as exc:
        raise InputError(f"{path}: cannot read scenario: {exc.strerror}") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise InputError(" ".join(f"{path}: not valid TOML: {exc}".split())) from None
    unknown = sorted(set(data) - {"meta", "maneuver", "simulation", "uncertainty", "faults"})
    if unknown:
        raise _err(path, unknown[0], "unknown section")
    meta = data.get("meta", {})
    if not isinstance(meta.get("name"), str):
        raise _err(path, "meta.name", "missing string")
    man = data.get("maneuver")
    if not isinstance(man, dict):
        raise _err(path, "[maneuver]", "missing section")
    values = {}
    for key, kind in _MANEUVER.items():
        if key not in man:
            raise _err(path, f"maneuver.{key}", "missing key")
        if kind is str:
            if not isinstance(man[key], str):
                raise _err(path, f"maneuver.{key}", "expected a string")
            values[key] = man[key]
        else:
            values[key] = _number(path, f"maneuver.{key}", man[key])
    if "prefilter" in man:
        if man["prefilter"] not in PREFILTERS:
            raise _err(path, "maneuver.prefilter", f"must be one of {PREFILTERS}")
        values["prefilter"] = man["prefilter"]
    extra = sorted(set(man) - set(_MANEUVER) - {"prefilter"})
    if extra:
        raise _err(path, f"maneuver.{extra[0]}", "unknown key")
    for key in ("velocity", "altitude", "omega", "zeta", "t_final"):
        if not values[key] > 0:
            raise _err(path, f"maneuver.{key}", "must be positive")
    sim = data.get("simulation", {})
    if not isinstance(sim, dict):
        raise _err(path, "[simulation]", "not a table")
    extra = sorted(set(sim) - set(_SIMULATION))
    if extra:
        raise _err(path, f"simulation.{extra[0]}", f"unknown key (expected {list(_SIMULATION)})")
    if "sample_time" in sim:
        values["sample_time"] = _number(path, "simulation.sample_time", sim["sample_time"])
        if not values["sample_time"] > 0:
            raise _err(path, "simulation.sample_time", "must be positive")
    if "record_every" in sim:
        every = sim["record_every"]
        if isinstance(every, bool) or not isinstance(every, int) or every < 1:
            raise _err(path, "simulation.record_every", "must be a positive integer")
        values["record_every"] = every
    unc = data.get("uncertainty", {})
    if not isinstance(unc, dict):
        raise _err(path, "[uncertainty]", "not a table")
    uncertainty = {k: _number(path, f"uncertainty.{k}", v) for k, v in unc.items()}
    for k, v in uncertainty.items():
        if v <= -100:
            raise _err(path, f"uncertainty.{k}", "a change of -100 % or less flips or zeroes it")
    faults = []
    raw_faults = data.get("faults", [])
    if not isinstance(raw_faults, list):
        raise _err(path, "faults", "expected [[faults]] entries")
    for i, f in enumerate(raw_faults):
        where = f"faults[{i}]"
        if not isinstance(f, dict):
            raise _err(path, where, "not a table")
        bad = sorted(set(f) - set(_FAULT_KEYS))
        if bad:
            raise _err(path, f"{where}.{bad[0]}", f"unknown key (expected {list(_FAULT_KEYS)})")
        channel = f.get("channel")
        if channel not in _CHANNELS:
            raise _err(path, f"{where}.channel", f"must be one of {_CHANNELS}, got {channel!r}")
        kind = f.get("kind")
        if kind not in FAULT_KINDS:
            raise _err(path, f"{where}.kind", f"must be one of {FAULT_KINDS}, got {kind!r}")
        fields = {
            k: _number(path, f"{where}.{k}", f[k])
            for k in ("t_fault", "effectiveness", "bias", "duration")
            if k in f
        }
        if "location" in f:
            fields["location"] = f["location"]
        try:
            faults.append((channel, Fault(kind=kind, **fields)))
        except ValueError as exc:
            raise _err(path, where, str(exc)) from None
    try:
        load_parameters(values["model"]).with_values(**dict.fromkeys(uncertainty, 1.0))
    except KeyError as exc:
        raise _err(path, "uncertainty", str(exc)) from None
    except Exception as exc:  # noqa: BLE001 - a bad parameter-set name, reported as input
        raise _err(path, "maneuver.model", str(exc)) from None
    return Scenario(
        name=meta["name"],
        description=str(meta.get("description", "")),
        uncertainty=MappingProxyType(uncertainty),
        faults=tuple(faults),
        origin=str(path),
        sha256=hashlib.sha256(raw).hexdigest(),
        **values,
    )
