"""The theta_hat projection option and the validator's leakage-equilibrium warning
(docs/smc-analysis.md s2)."""

import numpy as np
import pytest

from fahvctl.analysis.leakage import critical_s_norm, leakage_equilibrium
from fahvctl.analysis.validate import validate_design
from fahvctl.designs.smc_design import load_design
from fahvctl.studies import seed as study


@pytest.fixture(scope="module")
def matched_pair():
    plain = study.seed_case("m", truth="design-model", t_final=110.0)
    proj = study.seed_case(
        "mp", truth="design-model", t_final=110.0, options={"theta_projection": True}
    )
    return study.run_cases([plain, proj], progress=None)


def test_critical_s_is_where_the_equilibrium_crosses_one():
    kw = {"drift_norm": 374.0, "k_min": 10.0, "tau": 0.7, "eps0": 1.0, "eps1": 0.01}
    s = critical_s_norm(**kw)
    # Oracle: the defining equation, evaluated directly on both sides of the root.
    assert leakage_equilibrium(s * (1 - 1e-6), **kw) < 1.0 < leakage_equilibrium(s * 1.01, **kw)


def test_validator_warns_without_failing():
    report = validate_design(load_design("wang2013"))
    (check,) = [c for c in report.checks if c.name == "adaptation.leakage_equilibrium"]
    assert report.passed and check.passed
    assert check.requirement.startswith("warning") and "theta_projection" in check.requirement
    # ||F_0|| ~ 4e2 at the seed trim (wang2013.toml comments): s_crit ~ 1/400.
    assert 1e-3 < check.value < 5e-3


def test_warning_predicts_the_matched_run(matched_pair):
    plain, _ = matched_pair
    res = plain.result
    t = np.asarray(res.time)
    window = (t >= 50.0) & (t < 100.0)
    s_norm = np.hypot(res["s_V"], res["s_h"])[window]
    checks = validate_design(load_design("wang2013")).checks
    s_crit = next(c.value for c in checks if c.name == "adaptation.leakage_equilibrium")
    # The validator's premise holds in the run (s stays under s_crit on the surface) ...
    assert np.max(s_norm) < s_crit
    # ... and so does its conclusion: theta_hat below 1, sigma_hat negative before the fault.
    theta = np.asarray(res["theta_hat"])[window]
    assert theta[-1] < 1.0 and np.all(np.asarray(res["sigma_hat"])[window][-100:] < 0.0)


def test_projection_keeps_theta_hat_at_least_one(matched_pair):
    plain, proj = matched_pair
    d = load_design("wang2013")
    theta = np.asarray(proj.result["theta_hat"])
    # Oracle: projection zeroes the rate at theta_hat <= 1; forward Euler can overshoot by at
    # most one step T p0 eps0 theta_hat (T = 1 ms).
    assert theta.min() >= 1.0 - proj.case.sample_time * d.p0 * d.eps0 * 1.0 - 1e-12
    assert np.all(np.asarray(proj.result["sigma_hat"]) >= 0.0)
    assert np.asarray(plain.result["theta_hat"]).min() < 0.5  # without it the hazard is real
    # Its effect at the fault: a smaller first surge of ||s|| (the robust term no longer
    # pushes s away from zero).
    t = np.asarray(proj.result.time)
    surge = (t >= 100.0) & (t < 100.5)
    peak = [
        float(np.max(np.hypot(r["s_V"], r["s_h"])[surge])) for r in (plain.result, proj.result)
    ]
    assert peak[1] < peak[0]
