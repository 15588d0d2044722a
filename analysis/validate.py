"""Every check of a sliding-mode design file, as run by ``fahvctl validate``.

:func:`validate_design` runs, in order: positivity of the gains, rates and initial estimates;
the monic Hurwitz tests (with the paper's printed condition as information); eq. 13 and the
exponent ranges; tau in (0, 1); the proof constants; the eq. (39) reaching-time bound when
the design states its W(0) assumptions; and the trim checks at the design's operating point.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

from fahvctl.analysis.checks import CheckResult, check_greater, check_open_interval, check_positive
from fahvctl.analysis.exponents import check_exponent_recursion, check_top_exponent
from fahvctl.analysis.finite_time import check_reaching_time
from fahvctl.analysis.hurwitz import hurwitz_checks
from fahvctl.analysis.leakage import check_leakage_equilibrium
from fahvctl.designs.smc_design import Design

__all__ = ["ValidationReport", "validate_design", "resolve_model"]

_POSITIVE = (
    "l1V", "l2V", "l3V", "l1h", "l2h", "l3h", "l4h", "kV", "kh",
    "p0", "p1", "eps0", "eps1", "theta_hat0", "v_hat0", "s_regularization",
)  # fmt: skip


@dataclasses.dataclass(frozen=True, kw_only=True)
class ValidationReport:
    """All check results for one design.

    Attributes
    ----------
    design : Design
    checks : tuple of CheckResult
    passed : bool
        Every check passed (informational checks always pass).
    """

    design: Design
    checks: tuple[CheckResult, ...]
    passed: bool

    def as_dict(self) -> dict:
        """``{"passed": bool, "checks": [...]}`` as printed by ``fahvctl validate --json``."""
        return {"passed": self.passed, "checks": [c.as_dict() for c in self.checks]}

    def failures(self) -> tuple[CheckResult, ...]:
        """The checks that failed."""
        return tuple(c for c in self.checks if not c.passed)


def resolve_model(design: Design) -> str:
    """The parameter set named by ``operating_point.model``: a built-in name, or a path taken
    relative to the design file's folder."""
    from fahvctl.model.parameters import builtin_sets

    model = design.model
    if model in builtin_sets() or design.origin.startswith("builtin:"):
        return model
    path = Path(model)
    if not path.is_absolute():
        path = Path(design.origin).parent / path
    return str(path)


def validate_design(design: Design, *, trim: bool = True) -> ValidationReport:
    """Run every check on a design.

    Parameters
    ----------
    design : Design
        From :func:`fahvctl.designs.smc_design.load_design`.
    trim : bool, optional
        Also trim at ``[operating_point]`` and check the trim (needs the parameter set).

    Returns
    -------
    ValidationReport

    Raises
    ------
    fahvctl.model.parameters.ParameterError
        If ``trim`` and the operating point's parameter set cannot be loaded.

    Examples
    --------
    >>> from fahvctl.designs.smc_design import load_design
    >>> validate_design(load_design("wang2013"), trim=False).passed
    True
    """
    d = design
    key = Design.key_of
    checks: list[CheckResult] = []
    for name in _POSITIVE:
        checks.append(check_positive(f"positive.{name}", key(name), getattr(d, name)))
    vs, hs = "velocity_surface", "altitude_surface"
    checks += hurwitz_checks(d.gains_V, chain="velocity", keys=("l1V", "l2V", "l3V"), section=vs)
    checks += hurwitz_checks(
        d.gains_h, chain="altitude", keys=("l1h", "l2h", "l3h", "l4h"), section=hs
    )
    checks.append(
        check_exponent_recursion(
            d.exponents_V, chain="velocity", keys=("a1V", "a2V", "a3V"), section=vs
        )
    )
    checks += check_top_exponent(
        d.a3V, d.eps_V, chain="velocity", key=key("a3V"), eps_key=key("eps_V")
    )
    checks.append(
        check_exponent_recursion(
            d.exponents_h, chain="altitude", keys=("a1h", "a2h", "a3h", "a4h"), section=hs
        )
    )
    checks += check_top_exponent(
        d.a4h, d.eps_h, chain="altitude", key=key("a4h"), eps_key=key("eps_h")
    )
    checks.append(check_open_interval("reaching_law.tau", key("tau"), d.tau, 0, 1))
    for name in ("delta0", "delta1"):
        if getattr(d, name) is not None:
            checks.append(check_greater(f"lyapunov.{name}", key(name), getattr(d, name), 0.5))
    if d.beta0 is not None:
        checks.append(check_open_interval("lyapunov.beta0", key("beta0"), d.beta0, 0, 1))
    stated = (d.sV0, d.sh0, d.mu, d.v_bound, d.beta0)
    if all(v is not None for v in stated):
        checks.append(
            check_reaching_time(
                s0=(d.sV0, d.sh0),
                mu=d.mu,
                v_bound=d.v_bound,
                theta_hat0=d.theta_hat0,
                v_hat0=d.v_hat0,
                p0=d.p0,
                p1=d.p1,
                k_V=d.kV,
                k_h=d.kh,
                beta0=d.beta0,
                tau=d.tau,
            )
        )
    if trim:
        from fahvctl.analysis.trim_checks import trim_checks
        from fahvctl.model.parameters import load_parameters
        from fahvctl.model.trim import trim as trim_at

        _check_operating_point(d)
        params = load_parameters(resolve_model(d))
        checks.append(_condition_within_limits(d, params))
        tp = trim_at(d.velocity, d.altitude, d.gamma, params)
        checks += trim_checks(tp)
        checks.append(check_leakage_equilibrium(d, _drift_norm(tp) if tp.success else None))
    else:
        checks.append(check_leakage_equilibrium(d))
    return ValidationReport(design=d, checks=tuple(checks), passed=all(c.passed for c in checks))


def _drift_norm(tp) -> float:
    """``||(f_V, f_h)||`` of the design model at the trim (the law's ||F|| with no command)."""
    import numpy as np

    from fahvctl.model.iolin import io_chain

    _, fvec, _ = io_chain(tp.states, tp.params.design_model().vector)
    return float(np.hypot(*fvec))


def _check_operating_point(d: Design) -> None:
    """Refuse an operating point no trim can use (bad input, before any work)."""
    from fahvctl import bounds
    from fahvctl.designs.smc_design import DesignError
    from fahvctl.tomlfiles import check_range

    for key, value, limits in (
        ("velocity", d.velocity, bounds.VELOCITY),
        ("altitude", d.altitude, bounds.ALTITUDE),
        ("gamma", d.gamma, bounds.GAMMA_RAD),
    ):
        check_range(
            value,
            lambda problem, allowed, key=key: DesignError(
                d.origin, f"operating_point.{key}", problem, allowed
            ),
            **limits,
        )


def _condition_within_limits(d: Design, params) -> CheckResult:
    """The operating point must lie inside the parameter set's trusted V and h limits."""
    v_lo, v_hi, h_lo, h_hi = (params[k] for k in ("V_min", "V_max", "h_min", "h_max"))
    ok = bool(v_lo <= d.velocity <= v_hi and h_lo <= d.altitude <= h_hi)
    return CheckResult(
        name="operating_point.within_model_limits",
        passed=ok,
        value=[d.velocity, d.altitude],
        requirement=(
            f"V in [{v_lo:g}, {v_hi:g}] ft/s and h in [{h_lo:g}, {h_hi:g}] ft "
            f"(limits of {params.name})"
        ),
        message=f"operating point V = {d.velocity:g} ft/s, h = {d.altitude:g} ft "
        + ("inside" if ok else "OUTSIDE")
        + f" the trusted limits of {params.name}",
    )
