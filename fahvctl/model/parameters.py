"""Vehicle parameter sets as data: TOML files with a value, units, status and source per entry.

Two sets ship with the package (``fahvctl/model/data``):

- ``parker2007-rigid``: the confirmed rigid curve-fit coefficients;
- ``flexible``: the same rigid coefficients plus a ganged canard and elastic coupling whose
  values are *illustrative* (not publicly available). Every report using it says so.

A user's own file loads by path with :func:`load_parameters`. Errors name the file, the key
and the problem (:class:`ParameterError`).
"""

from __future__ import annotations

import dataclasses
import difflib
import hashlib
import math
import tomllib
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from types import MappingProxyType

import numpy as np

from fahvctl.model import layout

__all__ = [
    "STATUSES",
    "Coefficient",
    "ParameterError",
    "VehicleParameters",
    "builtin_sets",
    "load_parameters",
    "resolve_parameters",
]

STATUSES = ("confirmed", "reproduced", "illustrative")
"""Provenance statuses, strongest first."""

_ENTRY_FIELDS = ("value", "units", "status", "source")
_TOP_LEVEL = ("meta",) + tuple(layout.SECTIONS)
_META_FIELDS = {"name": True, "description": False, "source": False}
_MODEL_SECTIONS = ("rigid", "engine", "structure", "canard", "coupling")
_POSITIVE = (
    "mass",
    "inertia_yy",
    "reference_area",
    "mean_chord",
    "rho0",
    "scale_height",
    "gravity",
    "zeta_n",
    "omega_n",
    "omega_1",
    "omega_2",
    "omega_3",
)
_ORDERED = (
    ("Phi_min", "Phi_max"),
    ("delta_e_min", "delta_e_max"),
    ("alpha_min", "alpha_max"),
    ("V_min", "V_max"),
    ("h_min", "h_max"),
)


class ParameterError(ValueError):
    """A parameter file that cannot be used, with the file, the key and the problem.

    Parameters
    ----------
    path : str
        The file (or built-in set name).
    key : str
        Dotted key, e.g. ``rigid.mass.value``.
    problem : str
        What is wrong.
    """

    def __init__(self, path: str, key: str, problem: str):
        self.path = str(path)
        self.key = key
        self.problem = problem
        where = f"{self.path}: {key}: " if key else f"{self.path}: "
        super().__init__(where + problem)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Coefficient:
    """One model coefficient with its provenance."""

    name: str
    section: str
    value: float
    units: str
    status: str
    source: str


@dataclasses.dataclass(frozen=True, kw_only=True)
class VehicleParameters:
    """A complete, immutable vehicle parameter set.

    Attributes
    ----------
    name : str
        Set name from ``[meta]``.
    origin : str
        ``builtin:<name>`` or the path the set was read from.
    sha256 : str
        Hash of the file's bytes (provenance).
    description : str
        Free text from ``[meta]``.
    coefficients : Mapping[str, Coefficient]
        Every coefficient by name. Absent optional sections appear with value 0 and status
        ``"confirmed"`` only in the sense of "deliberately zero"; see :attr:`absent_sections`.
    absent_sections : tuple of str
        Optional sections the file did not give (their coefficients are zero).
    variant : str
        ``"full"`` (truth model) or ``"design"`` (no elastic terms in the forces, no elevator
        or canard in lift and drag; docs/model.md s4.1).
    overrides : Mapping[str, float]
        Values changed from the file by :meth:`with_values` (for uncertainty studies).
    vector : ndarray
        Read-only flat vector in :mod:`fahvctl.model.layout` order (as the physics reads it).
    """

    name: str
    origin: str
    sha256: str
    description: str
    coefficients: Mapping[str, Coefficient]
    absent_sections: tuple[str, ...] = ()
    variant: str = "full"
    overrides: Mapping[str, float] = dataclasses.field(
        default_factory=lambda: MappingProxyType({})
    )
    vector: np.ndarray = dataclasses.field(init=False, repr=False, compare=False)

    def __post_init__(self):
        if self.variant not in ("full", "design"):
            raise ValueError(f"variant must be 'full' or 'design', not {self.variant!r}")
        vec = np.empty(layout.N_PARAMETERS)
        for i, key in enumerate(layout.PARAMETER_NAMES[: -len(layout.FLAGS)]):
            vec[i] = self.overrides.get(key, self.coefficients[key].value)
        flag = 1.0 if self.variant == "full" else 0.0
        vec[layout.FLAG_FLEX_FORCES] = flag
        vec[layout.FLAG_ELEVATOR_LIFT_DRAG] = flag
        vec.setflags(write=False)
        object.__setattr__(self, "vector", vec)

    def __getitem__(self, key: str) -> float:
        """Value of a coefficient or limit by name (after overrides)."""
        return float(self.vector[layout.PARAMETER_NAMES.index(key)])

    @property
    def status(self) -> str:
        """Weakest provenance status over the model coefficients (limits excluded)."""
        worst = 0
        for c in self.coefficients.values():
            if c.section in _MODEL_SECTIONS and c.section not in self.absent_sections:
                worst = max(worst, STATUSES.index(c.status))
        if self.overrides:
            worst = STATUSES.index("illustrative")
        return STATUSES[worst]

    @property
    def illustrative(self) -> bool:
        """True when any model coefficient in use is illustrative."""
        return self.status == "illustrative"

    @property
    def has_canard(self) -> bool:
        """True when the elevator gangs a canard (k_ec != 0)."""
        return self["k_ec"] != 0.0

    def design_model(self) -> VehicleParameters:
        """The same coefficients with the design-model flags (docs/model.md s4.1)."""
        return dataclasses.replace(self, variant="design")

    def full_model(self) -> VehicleParameters:
        """The same coefficients as the full (truth) model."""
        return dataclasses.replace(self, variant="full")

    def with_values(self, **values: float) -> VehicleParameters:
        """A copy with some coefficient values replaced (recorded in :attr:`overrides`).

        Raises
        ------
        KeyError
            For a name that is not a coefficient.
        """
        for key, val in values.items():
            if key not in self.coefficients:
                raise KeyError(f"{key!r} is not a coefficient of {self.name}")
            if not math.isfinite(float(val)):
                raise ValueError(f"{key} must be finite, got {val!r}")
        merged = dict(self.overrides)
        merged.update({k: float(v) for k, v in values.items()})
        return dataclasses.replace(self, overrides=MappingProxyType(merged))

    def with_coupling_zeroed(self) -> VehicleParameters:
        """A copy with every elastic coupling coefficient set to zero."""
        return self.with_values(**{k: 0.0 for k in layout.SECTIONS["coupling"]})

    def provenance(self) -> dict:
        """A JSON-ready description of where this set came from."""
        return {
            "name": self.name,
            "origin": self.origin,
            "sha256": self.sha256,
            "variant": self.variant,
            "status": self.status,
            "illustrative": self.illustrative,
            "absent_sections": list(self.absent_sections),
            "overrides": dict(self.overrides),
        }

    def label(self) -> str:
        """Short human label, with an ILLUSTRATIVE warning where it applies."""
        text = f"{self.name} ({self.variant} model, status: {self.status})"
        if self.illustrative:
            text += " -- ILLUSTRATIVE coefficients, not published values"
        return text


def resolve_parameters(params: VehicleParameters | str | None) -> VehicleParameters:
    """Accept a parameter set, a built-in name or a path; ``None`` means ``"flexible"``."""
    if params is None:
        return load_parameters("flexible")
    if isinstance(params, VehicleParameters):
        return params
    return load_parameters(params)


def builtin_sets() -> tuple[str, ...]:
    """Names of the parameter sets shipped with fahvctl."""
    files = resources.files("fahvctl.model") / "data"
    return tuple(sorted(f.name[:-5] for f in files.iterdir() if f.name.endswith(".toml")))


def load_parameters(source: str | Path = "flexible") -> VehicleParameters:
    """Load a vehicle parameter set by built-in name or by path.

    Parameters
    ----------
    source : str or Path
        A built-in name (see :func:`builtin_sets`) or a path to a TOML file.

    Returns
    -------
    VehicleParameters

    Raises
    ------
    ParameterError
        When the file is missing, is not TOML, or has an unknown, missing, mistyped or
        non-finite entry. The message names the file, the key and the problem.

    Examples
    --------
    >>> p = load_parameters("parker2007-rigid")
    >>> p["mass"]
    300.0
    """
    text_source = str(source)
    if isinstance(source, str) and source in builtin_sets():
        data = (resources.files("fahvctl.model") / "data" / f"{source}.toml").read_bytes()
        origin = f"builtin:{source}"
    else:
        path = Path(source)
        if not path.is_file():
            known = ", ".join(builtin_sets())
            raise ParameterError(
                text_source, "", f"no such file, and not a built-in set (built-in: {known})"
            )
        data = path.read_bytes()
        origin = str(path)
    return _parse(data, origin)


def _parse(data: bytes, origin: str) -> VehicleParameters:
    try:
        doc = tomllib.loads(data.decode("utf-8"))
    except UnicodeDecodeError as exc:
        raise ParameterError(origin, "", f"not UTF-8 text ({exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ParameterError(origin, "", f"not valid TOML ({exc})") from None

    for key in doc:
        if key not in _TOP_LEVEL:
            raise ParameterError(origin, key, "unknown section" + _suggest(key, _TOP_LEVEL))
    meta = doc.get("meta")
    if not isinstance(meta, dict):
        raise ParameterError(origin, "meta", "missing [meta] table with at least 'name'")
    for key in meta:
        if key not in _META_FIELDS:
            raise ParameterError(
                origin, f"meta.{key}", "unknown key" + _suggest(key, _META_FIELDS)
            )
    for key, required in _META_FIELDS.items():
        if key not in meta:
            if required:
                raise ParameterError(origin, f"meta.{key}", "missing")
            continue
        if not isinstance(meta[key], str):
            raise ParameterError(origin, f"meta.{key}", "must be a string")

    coefficients: dict[str, Coefficient] = {}
    absent = []
    for section, names in layout.SECTIONS.items():
        table = doc.get(section)
        if table is None:
            if section in layout.OPTIONAL_SECTIONS:
                absent.append(section)
                for name in names:
                    coefficients[name] = Coefficient(
                        name=name,
                        section=section,
                        value=0.0,
                        units="",
                        status="confirmed",
                        source=f"section [{section}] absent: zero by construction",
                    )
                continue
            raise ParameterError(origin, section, "missing section")
        if not isinstance(table, dict):
            raise ParameterError(origin, section, "must be a table")
        for key in table:
            if key not in names:
                raise ParameterError(
                    origin, f"{section}.{key}", "unknown coefficient" + _suggest(key, names)
                )
        for name in names:
            if name not in table:
                raise ParameterError(origin, f"{section}.{name}", "missing coefficient")
            coefficients[name] = _entry(origin, section, name, table[name])

    for name in _POSITIVE:
        if not coefficients[name].value > 0:
            sec = coefficients[name].section
            raise ParameterError(origin, f"{sec}.{name}.value", "must be positive")
    for lo, hi in _ORDERED:
        if not coefficients[lo].value < coefficients[hi].value:
            raise ParameterError(origin, f"limits.{lo}", f"must be below limits.{hi}")

    return VehicleParameters(
        name=meta["name"],
        origin=origin,
        sha256=hashlib.sha256(data).hexdigest(),
        description=meta.get("description", ""),
        coefficients=MappingProxyType(coefficients),
        absent_sections=tuple(absent),
    )


def _entry(origin: str, section: str, name: str, raw) -> Coefficient:
    key = f"{section}.{name}"
    if not isinstance(raw, dict):
        raise ParameterError(
            origin,
            key,
            "must be a table {value, units, status, source}, got " + type(raw).__name__,
        )
    for field in raw:
        if field not in _ENTRY_FIELDS:
            raise ParameterError(
                origin, f"{key}.{field}", "unknown field" + _suggest(field, _ENTRY_FIELDS)
            )
    for field in _ENTRY_FIELDS:
        if field not in raw:
            raise ParameterError(origin, f"{key}.{field}", "missing")
    value = raw["value"]
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ParameterError(
            origin, f"{key}.value", f"must be a number, got {type(value).__name__}"
        )
    if not math.isfinite(value):
        raise ParameterError(origin, f"{key}.value", f"must be finite, got {value}")
    for field in ("units", "source", "status"):
        if not isinstance(raw[field], str):
            raise ParameterError(origin, f"{key}.{field}", "must be a string")
    if raw["status"] not in STATUSES:
        raise ParameterError(
            origin, f"{key}.status", f"must be one of {', '.join(STATUSES)}, got {raw['status']!r}"
        )
    return Coefficient(
        name=name,
        section=section,
        value=float(value),
        units=raw["units"],
        status=raw["status"],
        source=raw["source"],
    )


def _suggest(key: str, choices) -> str:
    close = difflib.get_close_matches(str(key), list(choices), n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""
