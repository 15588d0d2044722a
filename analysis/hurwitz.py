"""Hurwitz tests for the sliding-surface gains (seed eqs. 11-12; docs/seed-errata.md s3.1).

On the sliding surface s = 0 the error dynamics are e_V''' = -G_V and e_h'''' = -G_h. Their
linear part (all exponents 1) has the characteristic polynomials

- velocity: ``p^3 + l3V p^2 + l2V p + l1V``,
- altitude: ``p^4 + l4h p^3 + l3h p^2 + l2h p + l1h``,

and the homogeneous finite-time result the seed cites (Bhat and Bernstein) needs these
**monic** polynomials to be Hurwitz. The paper prints ``l3V s^2 + l2V s + l1V`` and
``l4h s^3 + l3h s^2 + l2h s + l1h`` instead. The printed quadratic is Hurwitz for any
positive gains, so it is not sufficient (``l1V = 100, l2V = l3V = 1`` passes it, yet
``p^3 + p^2 + p + 100`` is unstable).
:func:`hurwitz_checks` tests the monic polynomial (the requirement) and reports the printed one
beside it as information.

The Routh-Hurwitz test here is exact: coefficients become :class:`fractions.Fraction` (a float
converts exactly to its binary value, a decimal string exactly to its decimal value), so a
marginal case is decided without rounding.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from fahvctl.analysis.checks import CheckResult

__all__ = ["routh_first_column", "is_hurwitz", "stability_margin", "hurwitz_checks"]


def _exact(c) -> Fraction:
    if isinstance(c, bool):
        raise TypeError("a coefficient must be a number, not bool")
    return c if isinstance(c, Fraction) else Fraction(c)


def routh_first_column(coefficients: Sequence) -> tuple[Fraction, ...]:
    """First column of the Routh array, exactly.

    Parameters
    ----------
    coefficients : sequence of int, float, str or Fraction
        Polynomial coefficients, highest degree first; the leading one must be nonzero.

    Returns
    -------
    tuple of Fraction
        One entry per row (degree + 1 entries). The computation stops at the first zero
        pivot; the remaining entries are then 0 (the polynomial is not Hurwitz).

    Examples
    --------
    >>> routh_first_column([1, 1, 1, 100])
    (Fraction(1, 1), Fraction(1, 1), Fraction(-99, 1), Fraction(100, 1))
    """
    a = [_exact(c) for c in coefficients]
    if not a or a[0] == 0:
        raise ValueError("the leading coefficient must be nonzero")
    n = len(a) - 1
    width = n // 2 + 1
    rows = [a[0::2] + [Fraction(0)] * (width - len(a[0::2]))]
    rows.append(a[1::2] + [Fraction(0)] * (width - len(a[1::2])))
    for _ in range(2, n + 1):
        r1, r2 = rows[-2], rows[-1]
        if r2[0] == 0:
            break
        new = [(r2[0] * r1[j + 1] - r1[0] * r2[j + 1]) / r2[0] for j in range(width - 1)]
        rows.append(new + [Fraction(0)])
    column = [r[0] for r in rows[: n + 1]]
    column += [Fraction(0)] * (n + 1 - len(column))
    return tuple(column)


def is_hurwitz(coefficients: Sequence) -> bool:
    """Exact Routh-Hurwitz test: every root has a negative real part.

    A zero in the first column means a root on the imaginary axis or in the right half
    plane, so the answer is False.

    Examples
    --------
    >>> is_hurwitz([1, 15, 15, 10]), is_hurwitz([1, 1, 1, 100])
    (True, False)
    """
    col = routh_first_column(coefficients)
    sign = 1 if col[0] > 0 else -1
    return all(c * sign > 0 for c in col)


def stability_margin(coefficients: Sequence) -> float:
    """Largest real part of the roots (numpy); negative for a Hurwitz polynomial [1/s].

    Examples
    --------
    >>> round(stability_margin([1, 3, 2]), 12)
    -1.0
    """
    roots = np.roots([float(_exact(c)) for c in coefficients])
    return float(np.max(roots.real)) if roots.size else float("-inf")


def _sign_changes(column) -> int:
    signs = [1 if c > 0 else -1 for c in column if c != 0]
    return sum(1 for s0, s1 in zip(signs, signs[1:], strict=False) if s0 != s1)


def hurwitz_checks(
    gains: Sequence, *, chain: str, keys: Sequence[str], section: str = ""
) -> tuple[CheckResult, CheckResult]:
    """The monic Hurwitz requirement and the paper's printed condition for one chain.

    Parameters
    ----------
    gains : sequence
        ``(l1, l2, ..., ln)`` of the chain, lowest power first (``l1V, l2V, l3V`` or
        ``l1h .. l4h``).
    chain : str
        ``"velocity"`` or ``"altitude"`` (used in the check names).
    keys : sequence of str
        Names of the gains (``l1V`` ...), for the polynomials and messages.
    section : str, optional
        Design-file section holding the keys, named in the messages.

    Returns
    -------
    (CheckResult, CheckResult)
        ``hurwitz.<chain>.monic`` (the requirement) and ``hurwitz.<chain>.printed``
        (informational: ``passed`` is always True; ``value`` says whether it holds).

    Examples
    --------
    >>> monic, printed = hurwitz_checks([100, 1, 1], chain="velocity", keys=["l1V", "l2V", "l3V"])
    >>> monic.passed, printed.value
    (False, True)
    """
    n = len(gains)
    var = "p"
    monic_coeffs = [1, *reversed(list(gains))]
    terms = [f"{var}^{n}"] + [
        f"{keys[i]} {var}^{i}" if i > 1 else (f"{keys[i]} {var}" if i == 1 else keys[i])
        for i in range(n - 1, -1, -1)
    ]
    poly = " + ".join(terms)
    col = routh_first_column(monic_coeffs)
    ok = is_hurwitz(monic_coeffs)
    margin = stability_margin(monic_coeffs)
    gains_text = ", ".join(f"{k} = {g:g}" for k, g in zip(keys, gains, strict=True))
    if section:
        gains_text = f"[{section}] {gains_text}"
    if ok:
        msg = f"{poly} is Hurwitz ({gains_text}); largest real part of the roots {margin:.4g}"
    else:
        rhp = _sign_changes(col)
        zero = any(c == 0 for c in col)
        why = (
            "a zero in the Routh column (root on or right of the imaginary axis)"
            if zero
            else f"{rhp} sign change(s) in the Routh column = {rhp} right-half-plane root(s)"
        )
        msg = (
            f"{poly} is NOT Hurwitz ({gains_text}): {why}; largest real part of the roots "
            f"{margin:+.4g}"
        )
    monic = CheckResult(
        name=f"hurwitz.{chain}.monic",
        passed=ok,
        value=margin,
        requirement=f"{poly} Hurwitz (exact Routh test; value = largest real part of roots)",
        message=msg,
    )
    printed_coeffs = list(reversed(list(gains)))
    printed_terms = [
        f"{keys[i]} s^{i}" if i > 1 else (f"{keys[i]} s" if i == 1 else keys[i])
        for i in range(n - 1, -1, -1)
    ]
    printed_poly = " + ".join(printed_terms)
    holds = printed_coeffs[0] != 0 and is_hurwitz(printed_coeffs)
    printed = CheckResult(
        name=f"hurwitz.{chain}.printed",
        passed=True,
        value=bool(holds),
        requirement=(
            f"informational, not required: the paper's printed condition {printed_poly} "
            "Hurwitz (insufficient; docs/seed-errata.md s3.1)"
        ),
        message=(
            f"paper's printed condition {printed_poly} "
            + ("holds" if holds else "does not hold")
            + ("" if holds == ok else f", while the monic test {'passes' if ok else 'FAILS'}")
        ),
    )
    return monic, printed
