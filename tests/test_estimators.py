"""Derivative estimators (fahvctl.sim.estimators), their accuracy analysis, and the SMC on them."""

import numpy as np
import pytest

from fahvctl.analysis.estimator_accuracy import accuracy_sweep, test_signal
from fahvctl.sim import estimators as E


@pytest.fixture(scope="module")
def sweep():
    return accuracy_sweep()


def test_levant_slopes_follow_the_homogeneity_law(sweep):
    # oracle: Levant (2003), error on f^(i) ~ eps^((n+1-i)/(n+1)): 2/3 and 1/3 for n = 2;
    # 0.1 of slack for a fit over four decades of a max-error statistic
    assert sweep.slope("differentiator", 1) == pytest.approx(2 / 3, abs=0.1)
    assert sweep.slope("differentiator", 2) == pytest.approx(1 / 3, abs=0.1)


@pytest.mark.parametrize("name", ["hgo", "eso"])
def test_linear_observers_amplify_noise_linearly(sweep, name):
    # oracle: a linear observer's noise-induced error is proportional to the noise (slope 1)
    for i in (1, 2):
        assert sweep.slope(name, i) == pytest.approx(1.0, abs=0.2)
    # ordering: the differentiator's error grows more slowly with the noise than theirs
    assert sweep.slope("differentiator", 1) < sweep.slope(name, 1) - 0.2


def test_levant_noise_free_error_shrinks_with_the_sample_time():
    # oracle: without noise the discrete differentiator's error on f' is O(L tau^2) (n = 2)
    errs = []
    for tau in (2e-3, 1e-3, 5e-4):
        t = np.arange(0.0, 10.0, tau)
        truth = test_signal(t)
        z = E.run_on_signal("differentiator", truth[0], tau, order=2, L=8.0)
        errs.append(np.abs(z[t > 5, 1] - truth[1, t > 5]).max())
    ratios = np.array(errs[:-1]) / np.array(errs[1:])
    assert np.all(ratios > 2.0)  # at least first order; 4 in theory, minus the max statistic


def test_eso_estimates_an_unknown_constant_disturbance():
    # f''' = c with no model (drive = 0): the ESO of order 3 has d -> c (its steady state)
    tau, c = 1e-3, 0.7
    t = np.arange(0.0, 10.0, tau)
    f = c * t**3 / 6.0
    z = E.run_on_signal("eso", f, tau, order=3, omega=10.0)
    assert z[-1, 3] == pytest.approx(c, rel=1e-3)
    assert z[-1, 1] == pytest.approx(c * t[-1] ** 2 / 2.0, rel=1e-3)


def test_euler_rate_lands_on_the_discrete_update():
    z = np.array([1.0, -2.0, 0.5])
    z_next = np.empty(3)
    E.levant_step(z, 1.2, 0.0, 5.0, np.array(E.LEVANT_LAMBDAS[2]), 1e-3, z_next)
    dz = np.empty(3)
    E.euler_rate(z, z_next, 1e-3, dz)
    np.testing.assert_allclose(z + 1e-3 * dz, z_next, rtol=0, atol=1e-15)


def test_binomial_gains_are_hurwitz():
    for m in range(1, 6):
        roots = np.roots(np.concatenate([[1.0], E.binomial_gains(m)]))
        assert np.allclose(roots, -1.0, atol=1e-2)  # (s + 1)^m: a root of multiplicity m


# --- the SMC's derivative source ---------------------------------------------------------------


@pytest.fixture(scope="module")
def seed_setup():
    from fahvctl import trim
    from fahvctl.studies.scenarios import load_scenario

    s = load_scenario("seed-fault")
    p = s.truth_parameters()
    return s, p, trim(s.velocity, s.altitude, 0.0, p)


def test_paper_and_calibrated_options_are_the_existing_controllers(seed_setup):
    from fahvctl.designs import smc

    _, _, tp = seed_setup
    assert np.array_equal(smc.create(tp, derivatives="paper").params, smc.create(tp).params)
    calibrated = smc.create(tp, derivatives="calibrated").params
    assert np.array_equal(calibrated, smc.create_trim_calibrated(tp).params)


def test_registry_builds_the_measured_variants(seed_setup):
    from fahvctl.designs.registry import create

    _, _, tp = seed_setup
    for name, n in (("afts-smc-diff", 11), ("afts-smc-hgo", 11), ("afts-smc-eso", 13)):
        ctrl = create(name, tp)
        assert ctrl.nstates == n and ctrl.compiled


def test_estimator_controller_refuses_another_sample_time(seed_setup):
    from fahvctl.designs import smc
    from fahvctl.sim.engine import simulate

    s, p, tp = seed_setup
    ctrl = smc.create(tp, derivatives="eso", sample_time=1e-3)
    with pytest.raises(ValueError, match="built for sample_time"):
        simulate(p, ctrl, s.reference(), x0=tp, t_final=0.01, sample_time=5e-4)


def test_eso_removes_the_velocity_miss_without_calibration(seed_setup):
    from fahvctl.designs import smc
    from fahvctl.sim.engine import simulate

    s, p, tp = seed_setup
    runs = {}
    for source in ("paper", "eso"):
        ctrl = smc.create(tp, derivatives=source)
        res = simulate(p, ctrl, s.reference(), x0=tp, t_final=s.t_final, actuator=s.actuator(p))
        assert res.success, res.message
        last = res.time > res.time[-1] - 50.0
        runs[source] = np.abs((res["V"] - res["V_d"])[last]).mean()
    # oracle: the paper's law settles at the G_V = 0 equilibrium shifted by the chain's bias
    # (about -21 ft/s, issue 11); the ESO estimates that bias as Delta F and cancels it
    assert runs["paper"] > 10.0
    assert runs["eso"] < 0.1 * runs["paper"]
