"""Gain-selection and trim checks, each with passing and failing cases.

Oracles: the Routh conditions worked by hand for cubics and quartics; numpy's roots; eq. 13
in closed form (1/a_i is an arithmetic progression); the exact solution of the comparison
equation W' = -beta0 k W^((1+tau)/2).
"""

import math
from fractions import Fraction

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fahvctl.analysis.checks import CheckResult, check_greater, check_open_interval, check_positive
from fahvctl.analysis.exponents import (
    EXPONENT_TOLERANCE,
    check_exponent_recursion,
    check_top_exponent,
    exponent_set,
    recursion_residuals,
)
from fahvctl.analysis.finite_time import (
    check_reaching_time,
    lyapunov_initial,
    reaching_time_bound,
)
from fahvctl.analysis.hurwitz import (
    hurwitz_checks,
    is_hurwitz,
    routh_first_column,
    stability_margin,
)

V_KEYS = ("l1V", "l2V", "l3V")
H_KEYS = ("l1h", "l2h", "l3h", "l4h")


# --- Hurwitz -------------------------------------------------------------------------------


def test_table1_gains_are_monic_hurwitz():
    for gains, keys, chain in (
        ((10, 15, 15), V_KEYS, "velocity"),
        ((15, 25, 20, 10), H_KEYS, "altitude"),
    ):
        monic, printed = hurwitz_checks(gains, chain=chain, keys=keys)
        assert monic.passed and printed.passed and printed.value is True
        # oracle: numpy's roots of the same monic polynomial
        roots = np.roots([1, *reversed(gains)])
        assert monic.value == pytest.approx(roots.real.max(), rel=1e-12)
        assert monic.value < 0


def test_printed_condition_holds_but_monic_fails():
    """docs/seed-errata.md s3.1: l1V = 100, l2V = l3V = 1."""
    monic, printed = hurwitz_checks((100, 1, 1), chain="velocity", keys=V_KEYS)
    assert not monic.passed
    assert printed.passed and printed.value is True  # informational, holds
    assert "l1V" in monic.message and "NOT Hurwitz" in monic.message
    assert "2 right-half-plane" in monic.message
    # oracle: numpy roots of p^3 + p^2 + p + 100 include a right-half-plane pair
    assert (
        monic.value == pytest.approx(np.roots([1, 1, 1, 100]).real.max(), rel=1e-12)
        and monic.value > 0
    )
    assert "informational" in printed.requirement


@given(
    st.fractions(min_value=Fraction(1, 100), max_value=100, max_denominator=1000),
    st.fractions(min_value=Fraction(1, 100), max_value=100, max_denominator=1000),
    st.fractions(min_value=Fraction(1, 100), max_value=100, max_denominator=1000),
)
@settings(max_examples=200, deadline=None)
def test_cubic_routh_matches_hand_condition(l1, l2, l3):
    """Analytic oracle: p^3 + l3 p^2 + l2 p + l1 (positive gains) is Hurwitz iff l3 l2 > l1."""
    assert is_hurwitz([1, l3, l2, l1]) == (l3 * l2 > l1)


@given(
    st.lists(
        st.fractions(min_value=Fraction(1, 50), max_value=50, max_denominator=100),
        min_size=4,
        max_size=4,
    )
)
@settings(max_examples=200, deadline=None)
def test_quartic_routh_matches_hand_condition(gains):
    """Analytic oracle (Lienard-Chipart for a quartic with positive coefficients):
    p^4 + a3 p^3 + a2 p^2 + a1 p + a0 is Hurwitz iff a3 a2 > a1 and a3 a2 a1 > a1^2 + a3^2 a0."""
    a0, a1, a2, a3 = gains
    expected = a3 * a2 > a1 and a3 * a2 * a1 > a1**2 + a3**2 * a0
    assert is_hurwitz([1, a3, a2, a1, a0]) == expected


def test_routh_exact_on_the_boundary():
    """l3 l2 = l1 exactly: a pair on the imaginary axis, not Hurwitz; a float test could err."""
    assert not is_hurwitz([1, Fraction(3, 10), Fraction(7, 10), Fraction(21, 100)])
    assert not is_hurwitz([1, "0.3", "0.7", "0.21"])  # decimal strings are exact too
    assert is_hurwitz([1, "0.3", "0.7", "0.2099999999999"])
    assert routh_first_column([1, 1, 1, 100])[2] == -99


def test_routh_rejects_zero_leading_and_counts_unstable():
    with pytest.raises(ValueError):
        routh_first_column([0, 1, 2])
    assert not is_hurwitz([1, -1, 2])
    assert not is_hurwitz([1, 0, 1])  # +/- j
    assert is_hurwitz([-1, -3, -2])  # same roots as p^2 + 3p + 2
    # oracle: roots of (p + 1)(p + 2) are -1, -2
    assert stability_margin([1, 3, 2]) == pytest.approx(-1.0, rel=1e-12)


def test_negative_gain_fails_monic_test():
    monic, printed = hurwitz_checks((15, 25, -20, 10), chain="altitude", keys=H_KEYS)
    assert not monic.passed
    assert printed.passed and printed.value is False  # reported, never a failure


# --- exponents -----------------------------------------------------------------------------


def test_table1_exponents_exact():
    assert exponent_set(Fraction(3, 4), 3) == (Fraction(1, 2), Fraction(3, 5), Fraction(3, 4))
    assert exponent_set("3/4", 4) == (
        Fraction(3, 7),
        Fraction(1, 2),
        Fraction(3, 5),
        Fraction(3, 4),
    )
    v = check_exponent_recursion(
        ["1/2", "3/5", "3/4"], chain="velocity", keys=("a1V", "a2V", "a3V")
    )
    h = check_exponent_recursion(
        [Fraction(3, 7), Fraction(1, 2), Fraction(3, 5), Fraction(3, 4)],
        chain="altitude",
        keys=("a1h", "a2h", "a3h", "a4h"),
    )
    assert v.passed and h.passed
    assert v.value == 0 and h.value == 0  # exact arithmetic: Table 1 satisfies eq. 13 exactly


@given(st.fractions(min_value=Fraction(1, 1000), max_value=Fraction(999, 1000)), st.integers(2, 6))
@settings(max_examples=100, deadline=None)
def test_exponent_set_is_harmonic(a_top, order):
    """Analytic oracle: eq. 13 makes 1/a_i arithmetic, 1/a_i = 1 + (n + 1 - i)(1/a_n - 1)."""
    d = 1 / a_top - 1
    expected = tuple(1 / (1 + (order + 1 - i) * d) for i in range(1, order + 1))
    assert exponent_set(a_top, order) == expected
    assert all(r == 0 for r in recursion_residuals(expected))


def test_exponent_decimals_within_tolerance_and_not():
    keys = ("a1h", "a2h", "a3h", "a4h")
    ok = check_exponent_recursion([0.4285714285714, 0.5, 0.6, 0.75], chain="altitude", keys=keys)
    bad = check_exponent_recursion([0.4286, 0.5, 0.6, 0.75], chain="altitude", keys=keys)
    # 3/7 - 0.4285714285714 = 2.9e-14 < EXPONENT_TOLERANCE = 1e-9 < 3/7 - 0.4286 = 2.9e-5
    assert ok.passed and not bad.passed
    assert ok.value < float(EXPONENT_TOLERANCE) < bad.value
    assert "a1h should be 3/7" in bad.message


def test_exponent_inconsistent_set_fails():
    c = check_exponent_recursion([0.5, 0.6, 0.7], chain="velocity", keys=("a1V", "a2V", "a3V"))
    assert not c.passed and "a2V" in c.message and "a1V" in c.message


def test_top_exponent_ranges():
    eps_ok, top_ok = check_top_exponent("3/4", "1/2", chain="velocity", key="a3V", eps_key="eps_V")
    assert eps_ok.passed and top_ok.passed
    _, low = check_top_exponent("0.4", "1/2", chain="velocity", key="a3V", eps_key="eps_V")
    _, one = check_top_exponent(1, "1/2", chain="velocity", key="a3V", eps_key="eps_V")
    bad_eps, _ = check_top_exponent("3/4", 1, chain="altitude", key="a4h", eps_key="eps_h")
    assert not low.passed and "a3V" in low.message
    assert not one.passed  # open interval: a3V = 1 is the asymptotic (linear) case
    assert not bad_eps.passed and "eps_h" in bad_eps.message


def test_generic_checks():
    assert check_positive("x", "s.x", 1e-9).passed and not check_positive("x", "s.x", 0.0).passed
    assert check_open_interval("t", "s.tau", 0.7, 0, 1).passed
    assert not check_open_interval("t", "s.tau", 0.0, 0, 1).passed
    assert not check_open_interval("t", "s.tau", 1.0, 0, 1).passed
    assert check_greater("d", "s.delta0", 0.51, 0.5).passed
    assert not check_greater("d", "s.delta0", 0.5, 0.5).passed
    c = check_positive("x", "s.kV", -2.0)
    assert isinstance(c, CheckResult) and "s.kV" in c.message
    assert set(c.as_dict()) == {"name", "passed", "value", "requirement", "message"}


# --- finite-time bound ----------------------------------------------------------------------


def test_lyapunov_initial_by_hand():
    # eq. (19) by hand: 1/2 (0.36^2 + 0.41^2 + 0.7 (1/0.7 - 1)^2 / 0.1 + (1 - 0.1)^2 / 10)
    W0 = lyapunov_initial(
        s0=(0.36, 0.41), mu=0.3, theta_hat0=1.0, v_bound=1.0, v_hat0=0.1, p0=0.1, p1=10.0
    )
    by_hand = 0.5 * (0.36**2 + 0.41**2 + 0.7 * (1 / 0.7 - 1) ** 2 / 0.1 + 0.9**2 / 10)
    assert W0 == pytest.approx(by_hand, rel=1e-14)  # same arithmetic, reordered
    with pytest.raises(ValueError):
        lyapunov_initial(s0=(0, 0), mu=1.0, theta_hat0=1, v_bound=0, v_hat0=0, p0=1, p1=1)


@pytest.mark.parametrize("tau", [0.3, 0.7, 0.95])
def test_reaching_time_equals_comparison_system(tau):
    """Oracle: W' = -beta0 k W^((1+tau)/2) integrated numerically reaches 0 at the bound."""
    from scipy.integrate import solve_ivp

    W0, k, beta0 = 2.5, 10.0, 0.5
    T = reaching_time_bound(W0, k=k, beta0=beta0, tau=tau)
    expo = (1 + tau) / 2
    level = 1e-4 * W0
    sol = solve_ivp(
        lambda t, w: [-beta0 * k * max(w[0], 0.0) ** expo],
        (0, 2 * T),
        [W0],
        events=lambda t, w: w[0] - level,
        rtol=1e-12,
        atol=1e-14,
    )
    t_hit = sol.t_events[0][0]
    # W reaches `level` at T - 2 level^((1-tau)/2) / (k beta0 (1-tau)) (the same separable
    # solution that gives eq. 39); the event time from DOP at rtol 1e-12 is good to ~1e-9
    # relative (the right-hand side is smooth away from W = 0): tolerance 1e-7
    remaining = 2 * level ** ((1 - tau) / 2) / (k * beta0 * (1 - tau))
    assert t_hit == pytest.approx(T - remaining, rel=1e-7)
    assert remaining > 0 and T > t_hit


def test_reaching_time_check_pass_and_fail():
    kw = dict(s0=(-0.36, 0.41), mu=0.3, v_bound=1.0, theta_hat0=1.0, v_hat0=0.1, p0=0.1, p1=10.0)
    ok = check_reaching_time(**kw, k_V=10.0, k_h=20.0, beta0=0.5, tau=0.7)
    assert ok.passed and "stated" in ok.message
    # the bound uses k = min(k_V, k_h) (eq. 23)
    W0 = lyapunov_initial(**kw)
    assert ok.value == pytest.approx(2 * W0**0.15 / (10.0 * 0.5 * 0.3), rel=1e-14)
    for bad in (
        dict(k_V=-1.0, k_h=10.0, beta0=0.5, tau=0.7),
        dict(k_V=10.0, k_h=10.0, beta0=1.0, tau=0.7),
        dict(k_V=10.0, k_h=10.0, beta0=0.5, tau=1.0),
    ):
        c = check_reaching_time(**kw, **bad)
        assert not c.passed and math.isinf(c.value)
    assert math.isinf(reaching_time_bound(1.0, k=1.0, beta0=0.5, tau=0.0))


# --- trim checks ----------------------------------------------------------------------------


def test_trim_checks_pass_at_the_seed_trim(flexible):
    from fahvctl.analysis.trim_checks import trim_checks
    from fahvctl.model.trim import trim

    checks = trim_checks(trim(7710.0, 85000.0, 0.0, flexible))
    assert [c.name for c in checks] == [
        "trim.residual",
        "trim.inputs_within_limits",
        "trim.alpha_in_fit_range",
        "trim.B_conditioning",
    ]
    assert all(c.passed for c in checks), [c.message for c in checks if not c.passed]


def test_trim_checks_fail_cases(flexible):
    from fahvctl.analysis.trim_checks import trim_checks
    from fahvctl.model.trim import trim

    # a slow flight needs more lift than the fits' alpha range gives: no trim
    slow = trim_checks(trim(2000.0, 100000.0, 0.0, flexible))
    assert not slow[0].passed and "no trim" in slow[0].message
    # tight input limits: the same trim, inputs outside the limits
    tight = flexible.with_values(delta_e_max=math.radians(2.0), Phi_max=0.2)
    c = trim_checks(trim(7710.0, 85000.0, 0.0, tight))
    assert c[0].passed and not c[1].passed
    # cond B at the seed trim is ~1.95 (see the passing case): a bound of 1.5 must fail it
    strict = trim_checks(trim(7710.0, 85000.0, 0.0, flexible), cond_max=1.5)
    assert not strict[3].passed
