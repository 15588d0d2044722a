"""The first-principles model: geometry closure, beam modes, calibration and trim."""

import math

import numpy as np
import pytest

from fahvctl.model.fp import calibrate, geometry, structure
from fahvctl.model.fp.geometry import GeometryError, load_model
from fahvctl.model.fp.trim import trim_fp
from fahvctl.model.parameters import builtin_sets, load_parameters
from fahvctl.model.trim import trim


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_geometry_closes(model):
    # oracle: the closure identity (research note s2.1) - the aftbody angle implied by the
    # other recalled dimensions equals the recalled tau2 to the 0.01 deg it is quoted to
    implied = geometry.closure_aftbody_angle(
        model["length"], model["forebody_length"], model["aftbody_length"],
        model["upper_angle_deg"], model["ramp_angle_deg"],
    )  # fmt: skip
    assert implied == pytest.approx(model["aftbody_angle_deg"], abs=0.005)
    total = model["forebody_length"] + model["engine_length"] + model["aftbody_length"]
    assert total == pytest.approx(model["length"], rel=1e-12)


def test_every_value_has_provenance(model):
    for entry in model.entries.values():
        assert entry.status in geometry.FP_STATUSES and entry.source.strip()


def test_geometry_that_does_not_close_is_refused(tmp_path):
    from importlib import resources

    text = (resources.files("fahvctl.model") / "data" / "fp-geometry.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(
        text.replace("engine_length = { value = 20.0", "engine_length = { value = 21.0")
    )
    with pytest.raises(GeometryError, match="engine|aftbody_length.*close"):
        load_model(bad)
    bad.write_text(
        text.replace(
            'units = "ft", status = "recalled", source = "L1',
            'units = "m", status = "recalled", source = "L1',
        )
    )
    with pytest.raises(GeometryError, match="forebody_length.units"):
        load_model(bad)


def test_fp_data_is_not_a_parameter_set():
    assert "fp-geometry" not in builtin_sets()


def test_beam_modes_match_the_set_frequencies(model):
    # oracle: the flexible set's frequencies (the beam was tuned to them); mean axes: the
    # modes are mass-orthogonal to rigid heave and pitch and mass-normalized
    md = model.modes()
    flex = load_parameters("flexible")
    target = [flex["omega_1"], flex["omega_2"], flex["omega_3"]]
    np.testing.assert_allclose(md.frequencies, target, rtol=1e-6)
    beam = md.beam
    x = np.linspace(0.0, beam.length, 4001)
    phi = md.value(x)
    dx = x[1] - x[0]
    w = np.full_like(x, dx)
    w[[0, -1]] = dx / 2
    dens = beam.uniform_mass * w
    point = [(xs, ms) for xs, ms in beam.point_masses]

    def inner(f, g):
        return (f * g * dens).sum() + sum(
            ms * np.interp(xs, x, f) * np.interp(xs, x, g) for xs, ms in point
        )

    one = np.ones_like(x)
    arm = x - beam.x_cg
    for i in range(3):
        # quadrature of cubic Hermite shapes on a 0.025 ft grid: 1e-4 relative
        assert inner(phi[i], phi[i]) == pytest.approx(1.0, rel=1e-4)
        assert abs(inner(phi[i], one)) < 1e-4 * math.sqrt(beam.mass)
        assert abs(inner(phi[i], arm)) < 1e-4 * math.sqrt(beam.inertia)
        assert phi[i][0] > 0
    assert beam.mass == pytest.approx(model["mass"], rel=1e-9)
    assert beam.x_cg == pytest.approx(model["x_cg"], rel=1e-6)


def test_uniform_beam_ratios():
    # oracle: free-free uniform beam, (beta L)^2 = 22.373, 61.673, 120.903 (Blevins)
    b = structure.Beam(length=100.0, uniform_mass=3.0, point_masses=(), bending_stiffness=2.69e8)
    f = structure.modes(b).frequencies
    np.testing.assert_allclose(f / f[0], [1.0, 61.673 / 22.373, 120.903 / 22.373], rtol=2e-3)


@pytest.mark.slow
def test_stored_calibration_is_the_optimum(model):
    # oracle: re-running the calibration from the stored values does not improve the fit by
    # more than 1 % (the stored values are the least-squares optimum, not hand-set numbers)
    rigid = load_parameters("parker2007-rigid")
    names = list(calibrate.CALIBRATED)
    base = calibrate.calibration_residuals(model, rigid)["rms"]
    again = calibrate.calibrate(model, rigid, names=names)
    for key in base:
        assert again.rms[key] > 0.97 * base[key] or again.rms[key] > base[key] - 1e-4
    assert sum(again.rms.values()) > 0.99 * sum(base.values())


def test_calibration_residuals_are_bounded(model):
    # the reported residuals of the calibrated model (coefficient units). The bound is the
    # first-principles physics' own disagreement with the curve-fit form, measured
    # (docs/first-principles.md s5): a regression guard, twice the measured values
    rms = calibrate.calibration_residuals(model, load_parameters("parker2007-rigid"))["rms"]
    assert rms["lift"] < 0.1 and rms["drag"] < 0.05 and rms["thrust"] < 0.05
    assert rms["moment"] < 0.11


def test_trim_against_the_rigid_set(model):
    # the first-principles trim at the seed condition against the rigid curve fit's trim:
    # alpha within 10 %, delta_e within 15 % (docs/first-principles.md s5 reports Phi, which
    # differs more: the engine calibration trades thrust level against its alpha slope)
    fp = trim_fp(model.rigid(), *calibrate.SEED_CONDITION)
    cf = trim(*calibrate.SEED_CONDITION, params="parker2007-rigid")
    assert fp.success
    assert fp.alpha == pytest.approx(cf.alpha, rel=0.10)
    assert fp.delta_e == pytest.approx(cf.delta_e, rel=0.15)
    flex = trim_fp(model, *calibrate.SEED_CONDITION)
    assert flex.success and np.all(np.abs(flex.eta) < 5)
