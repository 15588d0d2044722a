"""Where the leakage of the seed's adaptive law puts theta_hat (docs/smc-analysis.md s2).

The adaptive law (eq. 17) is ``theta_hat' = p0 (-eps0 theta_hat + psi ||s||)``, so for a slowly
varying ``||s||`` theta_hat relaxes, with time constant ``1/(p0 eps0)``, to the leakage
equilibrium

    theta_hat* = psi ||s|| / eps0,   psi = ||F|| + ||G|| + ||k o sig^tau(s)|| + v_hat,

with v_hat itself at its equilibrium ``v_hat* = ||s|| / eps1`` (eq. 18). On the sliding
surface ``G = 0`` and psi is bounded below by ``psi_min(||s||) = ||F_0|| + k_min ||s||^tau +
||s|| / eps1`` (for ``tau < 1``, ``|s_V|^(2 tau) + |s_h|^(2 tau) >= ||s||^(2 tau)``), with
``F_0`` the drift at the operating point. theta_hat* is increasing in ``||s||`` and is below 1
for every ``||s||`` under the root ``s_crit`` of ``psi_min(s) s = eps0``. A sliding-mode law
drives ``||s||`` towards 0, so wherever it succeeds theta_hat decays below 1, sigma_hat =
(theta_hat - 1) psi turns negative and the "robust" term ``(sigma_hat + v_hat) s/(||s|| +
epsilon)`` becomes positive feedback. The projection option of the SMC (``theta_projection``)
removes the hazard; the validator warns about it (a warning, not a failure).
"""

from __future__ import annotations

import math

from fahvctl.analysis.checks import CheckResult

__all__ = ["critical_s_norm", "leakage_equilibrium", "check_leakage_equilibrium"]


def leakage_equilibrium(s_norm: float, *, drift_norm: float, k_min: float, tau: float,
                        eps0: float, eps1: float) -> float:  # fmt: skip
    """theta_hat* for a steady ``||s||`` on the sliding surface (lower bound of psi used).

    Parameters
    ----------
    s_norm : float
        ``||s||`` [mixed units of s_V (ft/s^2) and s_h (ft/s^3)].
    drift_norm : float
        ``||F_0||`` at the operating point [ft/s^3, ft/s^4 mixed].
    k_min, tau : float
        Smallest reaching-law gain and the reaching-law exponent.
    eps0, eps1 : float
        Leakage constants of eqs. 17 and 18.

    Returns
    -------
    float

    Examples
    --------
    >>> leakage_equilibrium(0.0, drift_norm=400.0, k_min=10.0, tau=0.7, eps0=1.0, eps1=0.01)
    0.0
    """
    s = float(s_norm)
    psi = drift_norm + k_min * s**tau + s / eps1
    return psi * s / eps0


def critical_s_norm(*, drift_norm: float, k_min: float, tau: float, eps0: float,
                    eps1: float) -> float:  # fmt: skip
    """The ``||s||`` below which theta_hat* < 1 (bisection on the increasing theta_hat*).

    Examples
    --------
    >>> s = critical_s_norm(drift_norm=400.0, k_min=0.0, tau=0.7, eps0=1.0, eps1=1e9)
    >>> round(s * 400.0, 6)
    1.0
    """
    kw = {"drift_norm": drift_norm, "k_min": k_min, "tau": tau, "eps0": eps0, "eps1": eps1}
    lo, hi = 0.0, 1.0
    for _ in range(2100):  # doubling reaches float overflow (inf) long before this
        if not leakage_equilibrium(hi, **kw) < 1.0:
            break
        hi *= 2.0
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if leakage_equilibrium(mid, **kw) < 1.0:
            lo = mid
        else:
            hi = mid
    return 0.5 * (lo + hi)


def check_leakage_equilibrium(design, drift_norm: float | None = None) -> CheckResult:
    """Warn when the leakage equilibrium puts theta_hat below 1 on the sliding surface.

    Parameters
    ----------
    design : Design
        The sliding-mode design (its ``eps0``, ``eps1``, ``kV``, ``kh``, ``tau``, ``p0``).
    drift_norm : float, optional
        ``||F_0||`` at the operating point; None (no trim) uses 0, which only raises
        ``s_crit``.

    Returns
    -------
    CheckResult
        ``passed`` is always True (a warning never fails a design); ``requirement`` starts
        with ``"warning"`` (every eps0 > 0 has the hazard), or with ``"informational"`` when
        the constants are out of range and other checks already fail; ``value`` is
        ``s_crit``.
    """
    f0 = 0.0 if drift_norm is None else float(drift_norm)
    k_min = min(design.kV, design.kh)
    if not (design.p0 > 0 and design.eps0 > 0 and design.eps1 > 0 and 0 < design.tau < 1):
        return CheckResult(
            name="adaptation.leakage_equilibrium",
            passed=True,
            value="not evaluated",
            requirement="informational: needs p0, eps0, eps1 > 0 and tau in (0, 1)",
            message="adaptation: leakage equilibrium not evaluated (see the positivity and "
            "range checks)",
        )
    s_crit = critical_s_norm(
        drift_norm=f0, k_min=k_min, tau=design.tau, eps0=design.eps0, eps1=design.eps1
    )
    s0 = None
    if design.sV0 is not None and design.sh0 is not None:
        s0 = math.hypot(design.sV0, design.sh0)
    where = "at the operating point" if drift_norm is not None else "no trim: taken as 0"
    text = (
        f"theta_hat* = psi ||s|| / eps0 < 1 whenever ||s|| < {s_crit:.3g} (||F_0|| = {f0:.4g}, "
        f"{where}); a sliding mode drives ||s|| -> 0, so theta_hat decays below 1 "
        f"(time constant 1/(p0 eps0) = {1.0 / (design.p0 * design.eps0):.3g} s) and "
        "sigma_hat = (theta_hat - 1) psi < 0 turns the robust term into positive feedback"
    )
    if s0 is not None:
        text += f"; the stated ||s(0)|| = {s0:.3g} is " + (
            "already below it" if s0 < s_crit else "above it"
        )
    return CheckResult(
        name="adaptation.leakage_equilibrium",
        passed=True,
        value=s_crit,
        requirement=(
            "warning: theta_hat >= 1 at the leakage equilibrium; use the SMC's "
            "theta_projection option (docs/smc-analysis.md s2)"
        ),
        message="adaptation.eps0: " + text,
    )
