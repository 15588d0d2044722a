"""The flexible-derived parameter set against the first-principles model it was fitted to."""

import numpy as np
import pytest

from fahvctl.model.fp.calibrate import SEED_CONDITION
from fahvctl.model.fp.derive import derive
from fahvctl.model.fp.geometry import load_model
from fahvctl.model.fp.linear import fp_poles_and_zeros
from fahvctl.model.fp.trim import trim_fp
from fahvctl.model.linearize import linearize
from fahvctl.model.parameters import load_parameters
from fahvctl.model.plant import plant_system
from fahvctl.model.trim import trim


@pytest.fixture(scope="module")
def derived():
    return load_parameters("flexible-derived")


@pytest.fixture(scope="module")
def model(derived):
    return load_model(engine_zeta=derived["zeta_n"], engine_omega=derived["omega_n"])


def test_status_and_sources(derived):
    assert derived.status == "derived" and not derived.illustrative
    fitted = [c for c in derived.coefficients.values() if c.section in ("coupling",)]
    assert all(c.status == "derived" and "standard error" in c.source for c in fitted
               if not c.name.endswith("_dc"))  # fmt: skip
    assert derived["k_ec"] == 0.0  # the first-principles vehicle has no canard


def test_shipped_file_is_the_fit(derived, model):
    # oracle: refitting with the documented design (seed 16, 600 points) gives the shipped
    # coefficients (round-trip through the TOML text: repr of floats, exact)
    fit = derive(model, derived)
    for name, c in fit.coefficients.items():
        assert derived[name] == pytest.approx(c.value, rel=1e-9, abs=1e-12), name


def test_trim_matches_the_first_principles_model(derived, model):
    # the fitted set trims near the model it was fitted to: alpha within 10 %, Phi within
    # 25 %, delta_e within 20 % (the fit's residual at trim; reported by the study)
    fp = trim_fp(model, *SEED_CONDITION)
    cf = trim(*SEED_CONDITION, 0.0, derived)
    assert fp.success and cf.success
    assert cf.alpha == pytest.approx(fp.alpha, rel=0.10)
    assert cf.Phi == pytest.approx(fp.Phi, rel=0.25)
    assert cf.delta_e == pytest.approx(fp.delta_e, rel=0.20)
    # quasi-static first-mode deflection within 10 %
    assert cf.eta[0] == pytest.approx(fp.eta[0], rel=0.10)


def test_poles_and_nonminimum_phase_zero(derived, model):
    # oracle: the first-principles model's own linearization (finite differences). Both have
    # one unstable real pole (short period) and one real right-half-plane zero of h/delta_e
    # (the non-minimum-phase zero); the derived values within 30 % and 10 %
    fp_tp = trim_fp(model, *SEED_CONDITION)
    poles, zeros = fp_poles_and_zeros(model, fp_tp)
    lm = linearize(plant_system(derived), trim(*SEED_CONDITION, 0.0, derived))
    fp_unstable = poles[poles.real > 1e-2]
    cf_unstable = lm.poles[lm.poles.real > 1e-2]
    assert fp_unstable.size == 1 and cf_unstable.size == 1
    assert cf_unstable[0].real == pytest.approx(fp_unstable[0].real, rel=0.3)
    fp_rhp = zeros[(zeros.real > 1e-2) & (np.abs(zeros.imag) < 1e-6)]
    z = lm.zeros_h_delta_e
    cf_rhp = z[(z.real > 1e-2) & (np.abs(z.imag) < 1e-6)]
    assert fp_rhp.size == 1 and cf_rhp.size == 1
    assert cf_rhp[0].real == pytest.approx(fp_rhp[0].real, rel=0.10)
