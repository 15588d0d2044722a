"""Input-output linearization: generated code, derivative chains, input matrix, Assumption 2.

Oracles: (1) fourth-order finite differences of the chain along a tightly integrated
design-model trajectory; (2) the closed forms of B in docs/model.md s4.3, restated here
independently of the generated code; (3) the Taylor expansion of two trajectories that start
from the same state with different constant inputs (relative degrees).
"""

import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from fahvctl.model import iolin, physics
from fahvctl.model.trim import trim

SETS = ("parker2007-rigid", "flexible")


@pytest.fixture(scope="module", params=SETS)
def design_trim(request):
    from fahvctl import load_parameters

    p = load_parameters(request.param).design_model()
    return trim(7846.4, 85000.0, 0.0, p, throw=True)


def test_generated_module_is_fresh():
    """Regenerating from physics.py gives exactly the committed module."""
    sp = pytest.importorskip("sympy")
    from fahvctl.model import codegen

    text = codegen.generate_source()
    committed = codegen.GENERATED_PATH.read_text()
    if f"sympy {sp.__version__}" not in committed:
        pytest.fail("the committed module was generated with another sympy version; regenerate")
    assert text == committed, "stale: run python -m fahvctl.model.codegen"


def test_runtime_does_not_import_sympy():
    code = "import sys, fahvctl.model.iolin; print('sympy' in sys.modules)"
    out = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        check=True,
        cwd=Path(__file__).parent,  # test the installed package, not the source tree's
    )
    assert out.stdout.strip() == "False"


def test_design_model_ignores_flags_and_elastic_states(design_trim):
    """The generated code reads only the design states and implies the design flags."""
    p = design_trim.params
    x = design_trim.states.copy()
    ref = iolin.evaluate(x, p)
    x[[5, 6, 7, 8, 9, 10]] = [0.3, -1.0, 0.1, 2.0, 0.05, -3.0]
    other = iolin.evaluate(x, p.full_model())
    # exact oracle: the same floating-point operations on the same inputs
    assert other.f_V == ref.f_V and other.f_h == ref.f_h
    np.testing.assert_array_equal(other.B, ref.B)


def test_io_chain_tuple_matches_into(design_trim):
    chain, fvec, B = iolin.io_chain(design_trim.states, design_trim.params.vector)
    io = iolin.evaluate(design_trim.states, design_trim.params)
    # exact oracle: both wrappers call the same compiled kernel
    np.testing.assert_array_equal(chain, [io.V_dot, io.V_ddot, io.h_dot, io.h_ddot, io.h_dddot])
    np.testing.assert_array_equal(fvec, [io.f_V, io.f_h])
    np.testing.assert_array_equal(B, io.B)


def test_first_derivatives_match_physics(design_trim):
    """V' and h' from the chain equal the physics right-hand side at arbitrary inputs."""
    p = design_trim.params
    x = design_trim.states.copy()
    x[[1, 3, 4, 12]] = [0.01, 0.05, 0.02, 0.1]
    io = iolin.evaluate(x, p)
    for u in ([0.1, -0.2], [0.9, 0.3]):
        d = physics.rhs(x, np.array(u), p.vector)
        # same expressions, different operation order: rounding only (V' ~ 1e1 ft/s^2)
        assert io.V_dot == pytest.approx(d[0], rel=1e-12, abs=1e-12)
        assert io.h_dot == pytest.approx(d[2], rel=1e-12, abs=1e-12)


def _trajectory(design_trim, duration=2.0):
    p = design_trim.params
    x0, u0, vec = design_trim.states.copy(), design_trim.inputs.copy(), p.vector

    def u_of(t):
        return np.array([u0[0] + 0.05 * math.sin(0.9 * t), u0[1] + 0.02 * math.sin(1.7 * t + 0.3)])

    sol = solve_ivp(
        lambda t, x: physics.rhs(x, u_of(t), vec),
        (0.0, duration),
        x0,
        method="DOP853",
        rtol=1e-12,
        atol=1e-12 * np.maximum(1.0, np.abs(x0)),
        dense_output=True,
    )
    assert sol.success

    def chain(t):
        out = np.empty(11)
        iolin.io_chain_into(sol.sol(t), vec, out)
        top = out[5:7] + out[7:11].reshape(2, 2) @ u_of(t)
        # V', V'', V''', h', h'', h''', h''''
        return np.array([out[0], out[1], top[0], out[2], out[3], out[4], top[1]])

    return chain


def _fd_errors(chain, times, dt):
    """Max |5-point central difference of each chain member - the next member|."""
    errs = []
    for t in times:
        c = [chain(t + k * dt) for k in (-2, -1, 1, 2)]
        fd = (c[0] - 8 * c[1] + 8 * c[2] - c[3]) / (12 * dt)
        ref = chain(t)
        errs.append(fd[[0, 1, 3, 4, 5]] - ref[[1, 2, 4, 5, 6]])
    return np.abs(np.array(errs)).max(axis=0)


def test_chain_against_finite_differences_of_trajectory(design_trim):
    """d/dt of each chain member, by finite differences along a DOP853 trajectory under
    time-varying inputs, equals the next member; V''' and h'''' come from f + B u."""
    chain = _trajectory(design_trim)
    times = np.linspace(0.1, 1.9, 10)
    scale = np.abs(np.array([chain(t) for t in times])).max(axis=0)[[1, 2, 4, 5, 6]]
    coarse = _fd_errors(chain, times, 0.01)
    fine = _fd_errors(chain, times, 0.005)
    # The 5-point formula's truncation error is dt^4 |y^(5)| / 30: halving dt must divide the
    # mismatch by ~16 if the chain is right (a wrong derivative leaves an O(1) floor). The
    # band [8, 32] allows for the next-order term. Integration (rtol 1e-12) and dense-output
    # errors divided by dt stay below ~1e-9 relative, far under the mismatch measured here.
    ratio = coarse / fine
    assert np.all((ratio > 8) & (ratio < 32)), ratio
    # At dt = 0.005 s, with the fastest time scale tau ~ 0.2 s (engine 1/(zeta_n omega_n) =
    # 0.29 s, short period), (dt/tau)^4 / 30 ~ 1e-8 relative: bound 1e-7. A wrong term in the
    # chain would leave a mismatch of order 1e-3 or more of the signal.
    assert np.all(fine < 1e-7 * scale), fine / scale


def test_relative_degrees_from_step_inputs(design_trim):
    """V''' is the first derivative of V to depend on the inputs, h'''' the first for h.

    Two trajectories from the same state with constant inputs u0 and u0 + du: their difference
    is e_V(t) = (B du)_1 t^3/3! + O(t^4) and e_h(t) = (B du)_2 t^4/4! + O(t^5) exactly when
    V', V'' and h', h'', h''' are input-free. An input in a lower derivative would make
    e_V/t^3 grow like 1/t as t -> 0."""
    p = design_trim.params
    x0, u0, vec = design_trim.states.copy(), design_trim.inputs.copy(), p.vector
    du = np.array([0.1, 0.05])
    jump = iolin.evaluate(x0, p).B @ du

    def run(u):
        return solve_ivp(
            lambda t, x: physics.rhs(x, u, vec),
            (0.0, 0.05),
            x0,
            method="DOP853",
            rtol=1e-13,
            atol=1e-14 * np.maximum(1.0, np.abs(x0)),
            dense_output=True,
        ).sol

    sa, sb = run(u0), run(u0 + du)

    def ratios(t):
        e = sb(t) - sa(t)
        return np.array([e[0] / t**3 * 6 / jump[0], e[2] / t**4 * 24 / jump[1]])

    r1, r2 = ratios(0.01), ratios(0.02)
    # r(t) = 1 + c t + O(t^2) with |c| ~ 2 1/s (engine and short-period rates): it changes by
    # ~2 % from t = 0.01 to 0.02 s; a lower relative degree would double it (1/t growth).
    assert np.all(np.abs(r2 - r1) < 0.05), (r1, r2)
    # Richardson extrapolation to t = 0 removes c t; the O(t^2) remainder is ~(2 * 0.02)^2
    # ~ 2e-3 at most; integration error (rtol 1e-13) in e_h at t = 0.01 is < 1e-4 relative.
    limit = 2 * r1 - r2
    np.testing.assert_allclose(limit, 1.0, atol=3e-3)


def _closed_form_B(x, params):
    """docs/model.md s4.3, written out independently of the generated code."""
    V, gamma, h, alpha, Phi = x[0], x[1], x[2], x[3], x[11]
    g = params.__getitem__
    rho = g("rho0") * math.exp(-(h - g("h0")) / g("scale_height"))
    qbar = 0.5 * rho * V**2
    S, c, m, Iyy, wn = (
        g(k) for k in ("reference_area", "mean_chord", "mass", "inertia_yy", "omega_n")
    )
    b = [g(f"b{i}") for i in range(1, 9)]
    T = (
        (b[0] * Phi + b[1]) * alpha**3
        + (b[2] * Phi + b[3]) * alpha**2
        + (b[4] * Phi + b[5]) * alpha
        + (b[6] * Phi + b[7])
    )
    T_Phi = b[0] * alpha**3 + b[2] * alpha**2 + b[4] * alpha + b[6]
    T_a = 3 * (b[0] * Phi + b[1]) * alpha**2 + 2 * (b[2] * Phi + b[3]) * alpha + b[4] * Phi + b[5]
    L_a = qbar * S * g("CL_a")
    D_a = qbar * S * (2 * g("CD_a2") * alpha + g("CD_a"))
    CMd = g("c_e") + g("k_ec") * g("CM_dc")
    mom = qbar * S * c * CMd / Iyy
    b11 = wn**2 * T_Phi * math.cos(alpha) / m
    b12 = mom * (T_a * math.cos(alpha) - T * math.sin(alpha) - D_a) / m
    b21 = wn**2 * T_Phi * math.sin(alpha + gamma) / m
    b22 = (mom / m) * (
        (T_a * math.cos(alpha) - T * math.sin(alpha) - D_a) * math.sin(gamma)
        + (L_a + T_a * math.sin(alpha) + T * math.cos(alpha)) * math.cos(gamma)
    )
    det0 = wn**2 * T_Phi * qbar * S * c * CMd * (L_a * math.cos(alpha) + T + D_a * math.sin(alpha))
    det0 /= m**2 * Iyy
    return np.array([[b11, b12], [b21, b22]]), det0


@pytest.mark.parametrize("name", SETS)
def test_B_against_closed_forms(name):
    from fahvctl import load_parameters

    p = load_parameters(name)
    rng = np.random.default_rng(3)
    for _ in range(25):
        x = np.zeros(13)
        x[0] = rng.uniform(6000, 10000)
        x[1] = rng.uniform(-0.1, 0.1)
        x[2] = rng.uniform(70e3, 100e3)
        x[3] = rng.uniform(-0.08, 0.17)
        x[4] = rng.uniform(-0.1, 0.1)
        x[11] = rng.uniform(0.05, 1.5)
        x[12] = rng.uniform(-1, 1)
        B, _ = _closed_form_B(x, p)
        # analytic oracle; only the order of floating-point operations differs (entries are
        # sums of a few terms without catastrophic cancellation): 1e-10 relative
        np.testing.assert_allclose(iolin.evaluate(x, p).B, B, rtol=1e-10)
        x[1] = 0.0
        B, det0 = _closed_form_B(x, p)
        # det B at gamma = 0: b11 b22 - b12 b21 cancels partially (|b12 b21| << |b11 b22|)
        assert iolin.evaluate(x, p).det_B == pytest.approx(det0, rel=1e-9)
    # the canard enters C_M,d only through the ganged k_ec C_M^dc (zero for the rigid set)
    assert p.has_canard == (name == "flexible")


def test_input_matrix_map(design_trim, mplcleanup):
    p = design_trim.params
    m = iolin.input_matrix_map(
        p, [7000.0, 7846.4, 9000.0], [80e3, 85e3, 95e3], [-0.05, 0.03, 0.15]
    )
    assert m.det.shape == (3, 3, 3) and m.nonsingular
    # exact oracle: the map evaluates the same kernel as evaluate() at the same state
    x = np.zeros(13)
    x[[0, 2, 3, 11]] = [7846.4, 85e3, 0.03, m.Phi]
    io = iolin.evaluate(x, p)
    assert m.det[1, 1, 1] == pytest.approx(io.det_B, rel=1e-12)
    assert m.cond[1, 1, 1] == pytest.approx(io.cond_B, rel=1e-12)
    assert m.min_abs_det == pytest.approx(np.abs(m.det).min(), rel=0)
    assert m.max_cond == m.cond.max()
    i = np.unravel_index(np.argmax(m.cond), m.cond.shape)
    assert m.worst_cond_point == (m.velocities[i[0]], m.altitudes[i[1]], m.alphas[i[2]])

    from fahvctl.model.iolin_plots import plot_input_matrix_map

    fig = plot_input_matrix_map(m)
    assert len(fig.axes) >= 2


def test_input_matrix_map_detects_singularity(rigid):
    """A parameter set whose elevator has no moment makes B singular: the map must say so."""
    p = rigid.with_values(c_e=0.0)
    m = iolin.input_matrix_map(p, [7846.4], [85e3], [0.0, 0.05], Phi=0.3)
    assert not m.nonsingular
    assert "CHANGES SIGN OR VANISHES" in m.message
