"""Comparison designs (LQR, LMI, SLC, SMC ablations), scenarios and ``fahvctl compare``."""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np
import pytest
from browser import CHECK_SCRIPT, chromium

from fahvctl.errors import InputError
from fahvctl.model.trim import trim


@pytest.fixture(scope="module")
def tp():
    return trim(7710.0, 85000.0, 0.0, "flexible", throw=True)


# --- LQR ---------------------------------------------------------------------------------


def test_lqr_closed_loop_stable_on_linear_model(tp):
    from fahvctl.designs.lqr import load_lqr_design, lqr_gain

    K, poles, A, B = lqr_gain(tp, load_lqr_design())
    eig = np.linalg.eigvals(A - B @ K)
    # oracle: eigenvalues of the augmented linear closed loop recomputed with numpy (not the
    # poles ct.lqr returns); margin 1e-3 1/s is far above finite-difference round-off (1e-6)
    assert eig.real.max() < -1e-3
    # oracle: ct.lqr's own poles describe the same matrix (sorted, rel. 1e-6)
    np.testing.assert_allclose(np.sort_complex(eig), np.sort_complex(poles), rtol=1e-6)


def test_lqr_back_calculation_drives_command_to_limit(tp):
    from fahvctl.designs import statefeedback as law
    from fahvctl.designs.lqr import lqr_controller

    ctrl = lqr_controller(tp)
    p = np.array(ctrl.params)
    y = np.array(tp.states)
    y[0] += 300.0  # 300 ft/s too fast: Phi_c is driven far below its lower limit
    r = np.zeros(9)
    r[0], r[4] = tp.velocity, tp.altitude
    z = np.zeros(2)
    dz, out = ctrl.evaluate(0.0, z, y, r)
    u = out[:2]
    assert u[0] < p[law.P_UMIN]  # the case saturates (precondition)
    e = np.array([y[0] - r[0], y[2] - r[4]])
    K = np.array(p[law.P_K : law.P_K + 30]).reshape(2, 15)
    u_sat = np.clip(u, p[law.P_UMIN : law.P_UMIN + 2], p[law.P_UMAX : law.P_UMAX + 2])
    # oracle: the back-calculation definition, -K_I (z' - e) = -(u - sat u) / T_t, to
    # round-off (rel. 1e-9)
    np.testing.assert_allclose(
        -K[:, 13:] @ (dz - e), -(u - u_sat) * p[law.P_INV_TT], rtol=1e-9, atol=1e-12
    )


def test_lqr_design_file_errors(tmp_path):
    from fahvctl.designs.lqr import load_lqr_design

    bad = tmp_path / "bad.toml"
    text = (Path(__file__).parents[1] / "designs" / "lqr.toml").read_text()
    bad.write_text(text.replace("tracking_time = 1.0", "tracking_time = -1.0"))
    with pytest.raises(InputError, match="anti_windup.tracking_time"):
        load_lqr_design(bad)
    bad.write_text(text.replace('[meta]\nkind = "lqr"', '[meta]\nkind = "lmi"'))
    with pytest.raises(InputError, match="meta.kind"):
        load_lqr_design(bad)


# --- LMI ---------------------------------------------------------------------------------


def test_lmi_certificate_holds_at_every_vertex(tp):
    from fahvctl.designs.lmi import solve_lmi

    sol = solve_lmi(tp)
    assert sol.status == "optimal", sol.message
    assert len(sol.vertices) == 32
    S = np.diag(sol.scaling)
    X = S @ sol.X @ S  # Lyapunov matrix in unscaled coordinates: V = x^T X^-1 x
    P = np.linalg.inv(X)
    cols = [0, 1, 2, 3, 4, 11, 12, 13, 14]
    K = sol.gain[:, cols]
    alpha = sol.decay_rate
    for v in sol.vertices:
        Acl = v.A - v.B @ K
        M = Acl.T @ P + P @ Acl + 2.0 * alpha * P
        # oracle: the decay-rate Lyapunov inequality recomputed in the unscaled coordinates
        # (P-form, independent of the solver's scaled X-form): negative definite. Units make
        # P badly scaled (entries 1e-6..1e4), so no margin is meaningful here...
        assert np.linalg.eigvalsh(0.5 * (M + M.T)).max() < 0, v.label
        # ... but in the scaled X-form it is: the SDP asked for <= -margin I; half the margin
        # allows for the interior-point solver's feasibility tolerance (~1e-8)
        Si = np.linalg.inv(S)
        Acl_s = Si @ Acl @ S
        Ms = Acl_s @ sol.X + sol.X @ Acl_s.T + 2.0 * alpha * sol.X
        assert np.linalg.eigvalsh(0.5 * (Ms + Ms.T)).max() < -0.5 * sol.margin, v.label
        # oracle: a quadratic decay-rate certificate implies Re(eig) <= -alpha
        assert np.linalg.eigvals(Acl).real.max() < -alpha, v.label
        # not certified, checked: the 15-state loop with the elastic modes is stable too
        assert np.linalg.eigvals(v.A_full - v.B_full @ sol.gain).real.max() < 0, v.label


# --- SLC ---------------------------------------------------------------------------------


def test_slc_inner_loops_faster_than_outer(tp):
    from fahvctl.designs.slc import load_slc_design, loop_bandwidths

    bw = loop_bandwidths(load_slc_design())
    omega_1 = tp.params["omega_1"]
    chain = [bw["h"], bw["gamma"], bw["theta"], bw["Q"]]
    # oracle: time-scale separation by design, each loop at least 2x faster than the one
    # it serves (the design file states 2.5-4x), the fastest below the first elastic mode
    for outer, inner in zip(chain[:-1], chain[1:], strict=True):
        assert inner >= 2.0 * outer
    for loop in ("gamma", "theta", "Q"):
        assert bw[loop] < bw[f"filter_{loop}"] < omega_1
    assert bw["V"] < tp.params["omega_n"]  # V loop slower than the engine dynamics


# --- tracking of the nominal manoeuvre ----------------------------------------------------

# Stated bounds for the seed manoeuvre (+100 ft/s, +1000 ft through the prefilter, 200 s,
# healthy): peak |e_V| <= 15 ft/s (15 % of the step) and peak |e_h| <= 20 ft (2 % of the
# step), the run completes inside the alpha band, and the errors have settled at the end:
# |e_V(200)| <= 1 ft/s and |e_h(200)| <= 5 ft (the recovery bands of fahvctl.sim.metrics, with h
# at half the default 10 ft). The paper's SMC law (afts-smc) is not held to them: its
# derivative chain carries a known V bias on this set (designs/smc_law.py).
TRACKING_BOUNDS = {"peak_V": 15.0, "peak_h": 20.0, "final_V": 1.0, "final_h": 5.0}
TRACKED = ("lqr", "lmi", "slc", "afts-smc-trim", "afts-smc-frozen", "linear-smc")


@pytest.fixture(scope="module")
def nominal_study():
    from fahvctl.studies.compare import run_comparison

    return run_comparison(["nominal"], list(TRACKED), progress=False)


@pytest.mark.parametrize("name", TRACKED)
def test_design_tracks_nominal_maneuver(nominal_study, name):
    run = nominal_study.run("nominal", name)
    assert run.success, run.message
    m = run.metrics
    # oracle: the stated bounds above (requirements, not measured values)
    assert m["V_tracking"]["max_abs_error"] <= TRACKING_BOUNDS["peak_V"]
    assert m["h_tracking"]["max_abs_error"] <= TRACKING_BOUNDS["peak_h"]
    assert abs(m["V_tracking"]["final_error"]) <= TRACKING_BOUNDS["final_V"]
    assert abs(m["h_tracking"]["final_error"]) <= TRACKING_BOUNDS["final_h"]
    assert m["constraints"]["alpha_within_band"]


def test_linear_smc_has_unit_exponents():
    from fahvctl.designs.ablations import linear_design

    d = linear_design()
    # oracle: the definition of the linear-surface ablation (exact)
    assert all(x == 1 for x in (*d.exponents_V, *d.exponents_h)) and d.tau == 1.0


# --- scenarios -----------------------------------------------------------------------------


def test_builtin_scenarios_load():
    from fahvctl.studies.scenarios import builtin_scenarios, load_scenario

    names = builtin_scenarios()
    assert {"nominal", "seed-fault", "elevator-stuck", "aero-uncertainty"} <= set(names)
    assert len(names) == len(set(names)), names  # each scenario listed once
    s = load_scenario("aero-uncertainty")
    truth, nominal = s.truth_parameters(), s.nominal_parameters()
    # oracle: the file's +10 % on CL_a applied to the nominal value (rel. 1e-12)
    assert truth["CL_a"] == pytest.approx(1.1 * nominal["CL_a"], rel=1e-12)
    act = load_scenario("elevator-loe").actuator(nominal)
    assert act.Phi_c.fault.kind == "none" and act.delta_e.fault.kind == "loss_of_effectiveness"


@pytest.mark.parametrize(
    ("edit", "key"),
    [
        (("t_final = 200.0", "t_final = -1.0"), "maneuver.t_final"),
        (('kind = "loss_of_effectiveness"', 'kind = "melted"'), "faults[0].kind"),
        (("effectiveness = 0.7", "effectiveness = 0.7\nextra = 1"), "faults[0].extra"),
    ],
)
def test_scenario_errors_name_the_key(tmp_path, edit, key):
    from fahvctl.studies.scenarios import SCENARIO_DIR, load_scenario

    text = (SCENARIO_DIR / "seed-fault.toml").read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace(*edit))
    with pytest.raises(InputError, match=key.replace("[", r"\[").replace("]", r"\]")):
        load_scenario(bad)
    with pytest.raises(InputError, match="unknown scenario"):
        load_scenario("no-such-scenario")


# --- fahvctl compare ------------------------------------------------------------------------


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "fahvctl.cli", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=Path(__file__).parent,  # not the repository root: its fahvctl/ would shadow
    )


def test_compare_cli_reports_divergence_and_exit_codes(tmp_path):
    out = tmp_path / "cmp"
    # the stuck elevator (50 s) is not recoverable: every design leaves the alpha band
    # within ~6 s (measured); the study must report it and exit 0
    res = _cli(
        "compare", "--out", str(out), "--scenarios", "elevator-stuck,nominal",
        "--controllers", "lqr,slc", "--t-final", "60", "--no-progress",
    )  # fmt: skip
    assert res.returncode == 0, res.stderr
    report = (out / "report.html").read_text()
    assert "DIVERGED at" in report
    metrics = (out / "metrics.csv").read_text()
    assert "elevator-stuck,lqr,diverged" in metrics
    assert "nominal,lqr,completed" in metrics
    assert "ILLUSTRATIVE" in report
    bad = _cli("compare", "--out", str(out), "--controllers", "pid", "--no-progress")
    assert bad.returncode == 2 and "unknown controller" in bad.stderr


@pytest.mark.browser
def test_report_renders_in_headless_chromium(tmp_path):
    import re

    from fahvctl.studies.compare import run_comparison
    from fahvctl.studies.report_html import write_report

    exe = chromium()
    if exe is None:
        if os.environ.get("FAHVCTL_REQUIRE_BROWSER") == "1":
            pytest.fail("chromium not found and FAHVCTL_REQUIRE_BROWSER=1")
        pytest.skip("chromium not installed")
    comp = run_comparison(["nominal", "seed-fault"], ["lqr", "slc"], t_final=20.0, progress=False)
    paths = write_report(comp, tmp_path / "report")
    html_text = paths["html"].read_text()
    assert "http://" not in html_text and "https://" not in html_text  # self-contained
    n_img = html_text.count("<img ")
    check = tmp_path / "check.html"
    check.write_text(html_text.replace("</body>", CHECK_SCRIPT + "</body>"))
    profile = tempfile.mkdtemp(dir=tmp_path)
    res = subprocess.run(
        [exe, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
         "--no-first-run", "--disable-background-networking", "--disable-component-update",
         "--disable-sync", f"--user-data-dir={profile}", "--virtual-time-budget=10000",
         "--dump-dom", check.as_uri()],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    found = re.search(r"IMAGES LOADED (\d+) OF (\d+)", res.stdout)
    assert found, res.stderr[-2000:]
    # oracle: every <img> in the written file decoded in a real browser (exact count)
    assert int(found.group(2)) == n_img > 0
    assert int(found.group(1)) == n_img
