"""Homogeneity exponents of the sliding surfaces (seed eq. 13; docs/seed-errata.md s4).

For a chain of order n (velocity n = 3, altitude n = 4) with a_(n+1) = 1,

    a_(i-1) = a_i a_(i+1) / (2 a_(i+1) - a_i),

which is the same as saying that 1/a_i is an arithmetic progression ending at 1/a_(n+1) = 1
(Bhat and Bernstein's homogeneous chain). The top exponent must satisfy
a_n in (1 - eps, 1) with eps in (0, 1). Table 1 of the seed satisfies the recursion exactly:
a_3V = 3/4 gives 3/5, 1/2; a_4h = 3/4 gives 3/5, 1/2, 3/7.

Arithmetic is exact (:class:`fractions.Fraction`). A given set is compared with the recursion
within :data:`EXPONENT_TOLERANCE`, so exponents written as fraction strings ("3/7") pass
exactly, and decimal numbers pass when written with about ten significant digits.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

from fahvctl.analysis.checks import CheckResult, check_open_interval

__all__ = [
    "EXPONENT_TOLERANCE",
    "exponent_set",
    "recursion_residuals",
    "check_exponent_recursion",
    "check_top_exponent",
]

EXPONENT_TOLERANCE = Fraction(1, 10**9)
"""Largest ``|a_(i-1) - a_i a_(i+1) / (2 a_(i+1) - a_i)|`` accepted (absolute, dimensionless)."""


def _exact(a) -> Fraction:
    if isinstance(a, bool):
        raise TypeError("an exponent must be a number, not bool")
    return a if isinstance(a, Fraction) else Fraction(a)


def exponent_set(a_top, order: int) -> tuple[Fraction, ...]:
    """The whole exponent set ``(a_1, ..., a_order)`` from the top exponent ``a_order``.

    Parameters
    ----------
    a_top : int, float, str or Fraction
        ``a_3V`` (order 3) or ``a_4h`` (order 4); converted exactly.
    order : int
        Chain order (3 for V, 4 for h); ``a_(order+1) = 1``.

    Returns
    -------
    tuple of Fraction
        Lowest index first.

    Raises
    ------
    ValueError
        If a denominator ``2 a_(i+1) - a_i`` vanishes.

    Examples
    --------
    >>> [str(a) for a in exponent_set("3/4", 3)]
    ['1/2', '3/5', '3/4']
    >>> [str(a) for a in exponent_set("3/4", 4)]
    ['3/7', '1/2', '3/5', '3/4']
    """
    if order < 1:
        raise ValueError("order must be at least 1")
    values = [Fraction(1), _exact(a_top)]  # a_(n+1), a_n
    for _ in range(order - 1):
        upper, mid = values[-2], values[-1]
        den = 2 * upper - mid
        if den == 0:
            raise ValueError("2 a_(i+1) - a_i vanishes: no exponent set")
        values.append(mid * upper / den)
    return tuple(reversed(values[1:]))


def recursion_residuals(exponents: Sequence) -> tuple[Fraction, ...]:
    """``a_(i-1) - a_i a_(i+1) / (2 a_(i+1) - a_i)`` for a given set, with a_(n+1) = 1.

    Parameters
    ----------
    exponents : sequence
        ``(a_1, ..., a_n)``, lowest index first.

    Returns
    -------
    tuple of Fraction
        One residual per equation, for i = n down to 2 (``n - 1`` values). A vanishing
        denominator gives ``Fraction(10**18)`` (an unmistakable failure).
    """
    a = [_exact(v) for v in exponents] + [Fraction(1)]
    out = []
    for i in range(len(a) - 2, 0, -1):
        den = 2 * a[i + 1] - a[i]
        out.append(a[i - 1] - a[i] * a[i + 1] / den if den != 0 else Fraction(10**18))
    return tuple(out)


def check_exponent_recursion(
    exponents: Sequence, *, chain: str, keys: Sequence[str], section: str = ""
) -> CheckResult:
    """Check a given exponent set against eq. 13.

    Parameters
    ----------
    exponents : sequence
        ``(a_1, ..., a_n)`` as given by a design, lowest index first.
    chain : str
        ``"velocity"`` or ``"altitude"``.
    keys : sequence of str
        Names of the exponents (``a1V`` ...), for the message.
    section : str, optional
        Design-file section holding them, named in the message.

    Returns
    -------
    CheckResult
        ``exponents.<chain>.recursion``; ``value`` is the largest ``|residual|``.

    Examples
    --------
    >>> check_exponent_recursion(["1/2", "3/5", "3/4"], chain="velocity",
    ...                          keys=["a1V", "a2V", "a3V"]).passed
    True
    >>> check_exponent_recursion([0.5, 0.6, 0.7], chain="velocity",
    ...                          keys=["a1V", "a2V", "a3V"]).passed
    False
    """
    res = recursion_residuals(exponents)
    worst = max((abs(r) for r in res), default=Fraction(0))
    ok = worst <= EXPONENT_TOLERANCE
    try:
        expected = exponent_set(exponents[-1], len(exponents))
    except ValueError:  # e.g. a top exponent of 0: eq. 13 has no solution from it
        expected = None
        ok = False
    n = len(exponents)
    req = (
        f"a_(i-1) = a_i a_(i+1) / (2 a_(i+1) - a_i), a_{n + 1} = 1 (eq. 13), |residual| <= "
        f"{float(EXPONENT_TOLERANCE):g}"
    )
    given = ", ".join(f"{k} = {v}" for k, v in zip(keys, exponents, strict=True))
    where = f"[{section}] " if section else ""
    if ok:
        msg = f"{where}{given} satisfy eq. 13" + (
            " exactly" if worst == 0 else f" (|residual| {float(worst):.1e})"
        )
    elif expected is None:
        msg = (
            f"{where}eq. 13 has no exponent set from {keys[-1]} = {exponents[-1]} "
            "(a denominator 2 a_(i+1) - a_i vanishes)"
        )
    else:
        bad = [
            f"{k} should be {e} ({float(e):.10g})"
            for k, v, e in zip(keys[:-1], exponents[:-1], expected[:-1], strict=True)
            if abs(_exact(v) - e) > EXPONENT_TOLERANCE
        ]
        msg = (
            f"{where}exponents inconsistent with eq. 13 given {keys[-1]} = {exponents[-1]}: "
            + "; ".join(bad)
            + f" (largest residual {float(worst):.3g})"
        )
    return CheckResult(
        name=f"exponents.{chain}.recursion",
        passed=bool(ok),
        value=float(worst),
        requirement=req,
        message=msg,
    )


def check_top_exponent(
    a_top, eps, *, chain: str, key: str, eps_key: str
) -> tuple[CheckResult, CheckResult]:
    """``eps in (0, 1)`` and ``a_top in (1 - eps, 1)``.

    Returns
    -------
    (CheckResult, CheckResult)
        ``exponents.<chain>.eps_range`` and ``exponents.<chain>.top_range``.

    Examples
    --------
    >>> [c.passed for c in check_top_exponent("3/4", 0.5, chain="velocity", key="a3V",
    ...                                       eps_key="eps_V")]
    [True, True]
    """
    a = _exact(a_top)
    e = _exact(eps)
    eps_check = check_open_interval(f"exponents.{chain}.eps_range", eps_key, e, 0, 1)
    top = check_open_interval(f"exponents.{chain}.top_range", key, a, 1 - e, 1)
    top = CheckResult(
        name=top.name,
        passed=top.passed,
        value=top.value,
        requirement=f"{key} in (1 - {eps_key}, 1) = ({1 - e}, 1)",
        message=top.message + f" (lower bound 1 - {eps_key}, {eps_key} = {eps})",
    )
    return eps_check, top
