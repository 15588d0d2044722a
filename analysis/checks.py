"""The result object every analysis check returns, and the generic range checks.

A check never raises on a bad value: it returns a :class:`CheckResult` whose ``passed`` is
False and whose ``message`` names the key and says what is wrong. Informational results
(the paper's printed Hurwitz condition) have ``passed=True`` by construction and say so in
their ``requirement``: they never fail a design.
"""

from __future__ import annotations

import dataclasses
import math
from fractions import Fraction

__all__ = [
    "CheckResult",
    "check_positive",
    "check_open_interval",
    "check_greater",
    "json_value",
]


def json_value(value):
    """A JSON-ready version of a check value (Fractions as ``"p/q"`` strings, floats kept)."""
    if isinstance(value, Fraction):
        return str(value)
    if isinstance(value, (list, tuple)):
        return [json_value(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return str(value)
    return value


@dataclasses.dataclass(frozen=True, kw_only=True)
class CheckResult:
    """Outcome of one check.

    Attributes
    ----------
    name : str
        Dotted check name, e.g. ``hurwitz.velocity.monic``.
    passed : bool
        True when the requirement holds (always True for informational checks).
    value : object
        The quantity checked (a number, a Fraction, a list of them, or a string).
    requirement : str
        The condition, in words and symbols.
    message : str
        One line: what was found, naming the design key(s) involved.
    """

    name: str
    passed: bool
    value: object
    requirement: str
    message: str

    def as_dict(self) -> dict:
        """JSON-ready ``{"name", "passed", "value", "requirement", "message"}``."""
        return {
            "name": self.name,
            "passed": bool(self.passed),
            "value": json_value(self.value),
            "requirement": self.requirement,
            "message": self.message,
        }


def _fmt(value) -> str:
    return str(value) if isinstance(value, Fraction) else f"{value:g}"


def check_positive(name: str, key: str, value) -> CheckResult:
    """``value > 0`` (a gain, a rate, an initial estimate).

    Examples
    --------
    >>> check_positive("gains.kV", "reaching_law.kV", -1.0).passed
    False
    """
    ok = bool(value > 0)
    return CheckResult(
        name=name,
        passed=ok,
        value=value,
        requirement=f"{key} > 0",
        message=f"{key} = {_fmt(value)} " + ("is positive" if ok else "must be positive"),
    )


def check_open_interval(name: str, key: str, value, low, high) -> CheckResult:
    """``low < value < high``.

    Examples
    --------
    >>> check_open_interval("reaching_law.tau", "reaching_law.tau", 0.7, 0, 1).passed
    True
    """
    ok = bool(low < value < high)
    interval = f"({_fmt(low)}, {_fmt(high)})"
    return CheckResult(
        name=name,
        passed=ok,
        value=value,
        requirement=f"{key} in {interval}",
        message=f"{key} = {_fmt(value)} " + ("is" if ok else "is NOT") + f" in {interval}",
    )


def check_greater(name: str, key: str, value, bound) -> CheckResult:
    """``value > bound``."""
    ok = bool(value > bound)
    return CheckResult(
        name=name,
        passed=ok,
        value=value,
        requirement=f"{key} > {_fmt(bound)}",
        message=f"{key} = {_fmt(value)} " + ("is" if ok else "is NOT") + f" above {_fmt(bound)}",
    )
