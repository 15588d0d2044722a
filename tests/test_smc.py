"""The adaptive finite-time SMC: hand-checked law, regularization, ablations, wrappers, faults,
and closed-loop invariants on the seed manoeuvre."""

import dataclasses
import math

import numpy as np
import pytest

from fahvctl import trim
from fahvctl.designs import smc_law as law
from fahvctl.designs.smc import smc_controller
from fahvctl.designs.smc_design import load_design
from fahvctl.model.iolin import io_chain
from fahvctl.sim.actuators import Actuator, Fault, apply_virtual_fault, healthy_actuator
from fahvctl.sim.controllers import controller_system
from fahvctl.sim.engine import simulate
from fahvctl.sim.references import prefilter_reference, smooth_prefilter_reference

DESIGN = load_design("wang2013")


def sig(x, a):
    """Reference sig^a written independently of the compiled law."""
    return math.copysign(abs(x) ** a, x) if x != 0 else 0.0


def by_hand(design, vehicle, z, y, r, eps):
    """The law of docs/seed-errata.md s5, restated with numpy (the oracle)."""
    chain, f, B = io_chain(y, vehicle.design_model().vector)
    e = [y[0] - r[0], chain[0] - r[1], chain[1] - r[2]]
    eh = [y[2] - r[4], chain[2] - r[5], chain[3] - r[6], chain[4] - r[7]]
    GV = sum(
        lv * sig(ei, float(a))
        for lv, ei, a in zip(design.gains_V, e, design.exponents_V, strict=True)
    )
    Gh = sum(
        lh * sig(ei, float(a))
        for lh, ei, a in zip(design.gains_h, eh, design.exponents_h, strict=True)
    )
    s = np.array([e[2] + z[0], eh[3] + z[1]])
    F = np.array([f[0] - r[3], f[1] - r[8]])
    G = np.array([GV, Gh])
    ks = np.array([design.kV * sig(s[0], design.tau), design.kh * sig(s[1], design.tau)])
    psi = np.linalg.norm(F) + np.linalg.norm(G) + np.linalg.norm(ks) + z[3]
    sigma = (z[2] - 1.0) * psi
    U = -F - G - ks - (sigma + z[3]) * s / (np.linalg.norm(s) + eps)
    u = np.linalg.solve(B, U)
    dz = [
        GV,
        Gh,
        design.p0 * (-design.eps0 * z[2] + psi * np.linalg.norm(s)),
        design.p1 * (-design.eps1 * z[3] + np.linalg.norm(s)),
    ]
    return u, np.array(dz), s, sigma, psi, np.linalg.det(B)


@pytest.fixture(scope="module")
def seed_trim():
    return trim(7710.0, 85000.0)


def test_sig_is_odd_and_fractional():
    # Oracle: sign(x)|x|^a by hand; x**a would be NaN for x < 0.
    assert law.sig(-8.0, 1.0 / 3.0) == pytest.approx(-2.0, rel=1e-12)
    assert law.sig(8.0, 1.0 / 3.0) == pytest.approx(2.0, rel=1e-12)
    assert law.sig(0.0, 0.5) == 0.0


def test_design_model_trim_is_a_fixed_point(flexible):
    # Oracle: at a design-model equilibrium f + B u_trim = 0, so with zero errors and s = 0
    # the law returns exactly the design-model trim inputs.
    design_trim = trim(7710.0, 85000.0, 0.0, flexible.design_model())
    ctrl = smc_controller(DESIGN, design_trim, vehicle=flexible)
    r = np.array([7710.0, 0, 0, 0, 85000.0, 0, 0, 0, 0])
    dz, out = ctrl.evaluate(0.0, ctrl.z0, design_trim.states, r)
    np.testing.assert_allclose(out[:2], design_trim.inputs, rtol=1e-9)
    assert abs(out[2]) < 1e-12 and abs(out[3]) < 1e-12  # s_V, s_h
    # G_V, G_h: the trim's round-off residual (~1e-15) raised to the fractional exponents
    # (3/7..3/4) is ~1e-7, not zero; compare with the hand formula instead, and bound it.
    _, dz_ref, *_ = by_hand(DESIGN, flexible, ctrl.z0, design_trim.states, r, 10.0)
    np.testing.assert_allclose(dz[:2], dz_ref[:2], rtol=1e-9, atol=1e-15)
    assert np.all(np.abs(dz[:2]) < 1e-5)


@pytest.mark.parametrize("eps", [1e-3, 10.0])
def test_law_matches_hand_computation(seed_trim, flexible, eps):
    ctrl = smc_controller(DESIGN, seed_trim, s_regularization=eps)
    rng = np.random.default_rng(3)
    for _ in range(5):
        y = seed_trim.states.copy()
        y[0] += rng.normal(0, 5)
        y[2] += rng.normal(0, 50)
        y[3] += rng.normal(0, 0.005)
        y[4] += rng.normal(0, 0.01)
        y[12] += rng.normal(0, 0.05)
        z = np.array([rng.normal(0, 0.1), rng.normal(0, 0.1), 1.0 + rng.random(), rng.random()])
        r = np.array([7720.0, 0.3, 0.01, -0.001, 85100.0, 2.0, 0.1, -0.01, 0.001])
        dz, out = ctrl.evaluate(0.0, z, y, r)
        u, dz_ref, s, sigma, psi, det = by_hand(DESIGN, flexible, z, y, r, eps)
        # Same formula, two implementations in double precision: agreement to ~1e-10.
        np.testing.assert_allclose(out[:2], u, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(dz, dz_ref, rtol=1e-9, atol=1e-12)
        names = dict(zip(law.DIAGNOSTIC_NAMES, out[2:], strict=True))
        np.testing.assert_allclose([names["s_V"], names["s_h"]], s, rtol=1e-12, atol=1e-15)
        assert names["sigma_hat"] == pytest.approx(sigma, rel=1e-10)
        assert names["psi"] == pytest.approx(psi, rel=1e-10)
        assert names["det_B"] == pytest.approx(det, rel=1e-10)
        assert names["B_singular"] == 0.0


def test_regularization_finite_at_s_zero_and_unit_vector_limit(seed_trim, flexible):
    # At s = 0 exactly, s/||s|| is 0/0; the regularized law stays finite.
    design_trim = trim(7710.0, 85000.0, 0.0, flexible.design_model())
    r = np.array([7710.0, 0, 0, 0, 85000.0, 0, 0, 0, 0])
    z = np.array([0.0, 0.0, 2.0, 0.5])
    for eps in (1e-12, 1e-3, 10.0):
        ctrl = smc_controller(DESIGN, design_trim, vehicle=flexible, s_regularization=eps)
        _, out = ctrl.evaluate(0.0, z, design_trim.states, r)
        assert np.all(np.isfinite(out))
    # Away from s = 0, the robust term's magnitude is (sigma + v) ||s|| / (||s|| + eps),
    # which tends to sigma + v (the unit vector) as eps -> 0 and shrinks as eps grows.
    y = seed_trim.states
    z = np.array([0.05, -0.02, 2.0, 0.5])
    mags = []
    for eps in (1e-9, 1e-3, 1.0, 10.0):
        _, out_rob = smc_controller(DESIGN, seed_trim, s_regularization=eps).evaluate(0, z, y, r)
        _, out_none = smc_controller(
            DESIGN, seed_trim, s_regularization=eps, robust=False
        ).evaluate(0, z, y, r)
        d = dict(zip(law.DIAGNOSTIC_NAMES, out_rob[2:], strict=True))
        dn = dict(zip(law.DIAGNOSTIC_NAMES, out_none[2:], strict=True))
        term = np.hypot(d["U_1"] - dn["U_1"], d["U_2"] - dn["U_2"])
        snorm = np.hypot(d["s_V"], d["s_h"])
        expected = (d["sigma_hat"] + 0.5) * snorm / (snorm + eps)
        assert term == pytest.approx(expected, rel=1e-9)
        mags.append(term / (d["sigma_hat"] + 0.5))
    assert mags[0] == pytest.approx(1.0, rel=1e-6)  # the unit vector
    assert mags == sorted(mags, reverse=True)


def test_invalid_regularization_rejected(seed_trim):
    with pytest.raises(ValueError, match="s_regularization"):
        smc_controller(DESIGN, seed_trim, s_regularization=0.0)


def test_frozen_adaptation_ablation(seed_trim):
    ctrl = smc_controller(DESIGN, seed_trim, adapt=False)
    y = seed_trim.states.copy()
    y[0] += 3.0
    dz, _ = ctrl.evaluate(0.0, ctrl.z0, y, np.r_[7710.0, 0, 0, 0, 85000.0, 0, 0, 0, 0])
    assert dz[2] == 0.0 and dz[3] == 0.0
    assert dz[0] != 0.0  # the surfaces still integrate


def test_near_singular_B_gives_a_diagnostic(seed_trim):
    # A floor above |det B| (~1e6 here) must hold the trim inputs and raise the flag.
    ctrl = smc_controller(DESIGN, seed_trim, det_floor=1e9)
    _, out = ctrl.evaluate(
        0.0, ctrl.z0, seed_trim.states, np.r_[7710.0, 0, 0, 0, 85e3, 0, 0, 0, 0]
    )
    d = dict(zip(law.DIAGNOSTIC_NAMES, out[2:], strict=True))
    assert d["B_singular"] == 1.0
    np.testing.assert_array_equal(out[:2], seed_trim.inputs)
    assert np.isfinite(d["det_B"]) and abs(d["det_B"]) < 1e9


def test_ct_wrapper_runs_the_same_functions(seed_trim):
    ctrl = smc_controller(DESIGN, seed_trim)
    sys = controller_system(ctrl)
    y = seed_trim.states.copy()
    y[0] += 2.0
    r = np.r_[7712.0, 0.1, 0, 0, 85010.0, 0.5, 0, 0, 0]
    u = np.concatenate([y, r])
    z = np.array([0.01, -0.02, 1.5, 0.2])
    dz, out = ctrl.evaluate(0.0, z, y, r)
    # Oracle: identical compiled functions behind both interfaces; bitwise equal.
    np.testing.assert_array_equal(sys.dynamics(0.0, z, u), dz)
    np.testing.assert_array_equal(sys.output(0.0, z, u), out)
    assert "s_V" in sys.output_labels and "det_B" in sys.output_labels
    assert np.all(np.isfinite(sys.output(0.0, z, np.zeros(22))))  # python-control's zero pass


def test_virtual_input_fault_semantics(seed_trim, flexible):
    # Seed eq. 14: the plant receives u' with B u' = E B u (B of the design model at x),
    # which differs from the physical fault E u because B is not diagonal.
    base = healthy_actuator(flexible)
    virt = Actuator(
        Phi_c=dataclasses.replace(
            base.Phi_c,
            fault=Fault(
                kind="loss_of_effectiveness",
                t_fault=1.0,
                effectiveness=0.7,
                location="virtual_input",
            ),
        ),  # fmt: skip
        delta_e=dataclasses.replace(
            base.delta_e,
            fault=Fault(
                kind="loss_of_effectiveness",
                t_fault=1.0,
                effectiveness=0.5,
                location="virtual_input",
            ),
        ),  # fmt: skip
    )
    table = virt.table()
    x = seed_trim.states
    u = seed_trim.inputs.copy()
    before = u.copy()
    apply_virtual_fault(table, 0.5, x, flexible.vector, before)
    np.testing.assert_array_equal(before, u)  # healthy before the fault: identity
    after = u.copy()
    apply_virtual_fault(table, 2.0, x, flexible.vector, after)
    _, _, B = io_chain(x, flexible.vector)
    np.testing.assert_allclose(B @ after, np.diag([0.7, 0.5]) @ B @ u, rtol=1e-12)
    assert not np.allclose(after, np.array([0.7, 0.5]) * u, rtol=1e-3)


@pytest.fixture(scope="module")
def seed_runs(seed_trim):
    """The seed manoeuvre with the fault, paper law and calibrated chain (200 s, 1 kHz)."""
    from fahvctl.sim.actuators import loss_of_effectiveness

    p = seed_trim.params
    ref = prefilter_reference(7710.0, 85000.0, delta_velocity=100.0, delta_altitude=1000.0)
    act = loss_of_effectiveness(p, effectiveness=(0.7, 0.7), t_fault=100.0)
    runs = {}
    for offset in ("none", "trim"):
        ctrl = smc_controller(DESIGN, seed_trim, chain_offset=offset)
        runs[offset] = simulate(p, ctrl, ref, x0=seed_trim, t_final=200.0, actuator=act)
    return runs


def test_calibrated_law_tracks_after_prefilter_settles(seed_runs):
    res = seed_runs["trim"]
    assert res.success, res.message
    t = res.time
    late = t >= 180.0  # the prefilter (zeta omega = 0.057 1/s) is within 1e-4 of the step
    eV = np.abs(res["V"][late] - res["V_d"][late])
    eh = np.abs(res["h"][late] - res["h_d"][late])
    # Bounds: 1 % of the commanded steps (100 ft/s, 1000 ft), after the fault transient.
    assert eV.max() < 1.0 and eh.max() < 10.0
    # Adaptive gains stay positive and bounded (leakage): no drift to infinity.
    for name in ("theta_hat", "v_hat"):
        g = res[name]
        assert np.all(g > 0) and np.all(np.isfinite(g)) and g.max() < 1e3
        assert abs(g[-1] - g[t >= 180.0][0]) < 0.01 * g[-1]  # settled


def test_paper_law_bias_is_the_design_model_mismatch(seed_runs, flexible):
    """The paper's law settles with a V bias; it must be the one the design model's biased
    derivative chain predicts: at rest the true V', V'' are zero but the chain is not, and
    G_V = 0 then fixes e_V (oracle: the equilibrium of the velocity surface)."""
    res = seed_runs["none"]
    assert res.success, res.message
    x_end = res.states[-1]
    chain, _, _ = io_chain(x_end, flexible.design_model().vector)
    l1, l2, l3 = DESIGN.gains_V
    a1, a2, a3 = (float(a) for a in DESIGN.exponents_V)
    g = l2 * sig(chain[0], a2) + l3 * sig(chain[1], a3)
    predicted = -sig(g / l1, 1.0 / a1)
    measured = res["V"][-1] - res["V_d"][-1]
    assert abs(predicted) > 1.0  # the mismatch is not negligible on this model
    # The state is at rest to within the residual drift; 2 % covers it.
    assert measured == pytest.approx(predicted, rel=0.02)


def test_smooth_prefilter_has_continuous_derivatives():
    ref = smooth_prefilter_reference(7710.0, 85000.0, delta_velocity=100.0, delta_altitude=1e3)
    _, r0 = ref.evaluate(0.0, ref.w0)
    # Oracle: the fifth-order filter starts at rest, so every derivative starts at zero
    # (the seed's second-order filter jumps V_d'' to omega^2 dV = 0.36 ft/s^2).
    np.testing.assert_array_equal(r0, [7710.0, 0, 0, 0, 85000.0, 0, 0, 0, 0])
    dw, _ = ref.evaluate(0.0, ref.w0)
    assert dw[4] > 0 and dw[9] > 0  # only the highest derivative moves first
