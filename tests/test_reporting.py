"""Honest presentation: figures on the run's own span with the divergence marked, the two
final errors of report.md labelled, and rankings that name no best without a full field."""

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from fahvctl.cli import main
from fahvctl.studies import compare, plots, report
from fahvctl.studies import seed as study


@pytest.fixture(scope="module")
def diverged():
    # the paper's law on the rigid set leaves the fits' alpha range at ~3.4 s (see
    # test_study.test_diverging_case_is_reported_not_raised), its commands reaching ~1e6
    cr = study.run_case(study.seed_case("rigid", model="parker2007-rigid", t_final=30.0))
    assert not cr.result.success
    return cr


@pytest.fixture(scope="module")
def completed():
    cr = study.run_case(study.seed_case("flex", model="flexible", t_final=5.0))
    assert cr.result.success
    return cr


FIGURES = (plots.figure_tracking, plots.figure_states, plots.figure_sliding, plots.figure_modes)


@pytest.mark.parametrize("figure", FIGURES, ids=lambda f: f.__name__)
def test_diverged_run_is_drawn_on_its_own_span_and_marked(diverged, figure, mplcleanup):
    stop = diverged.result.final_time
    assert stop < 0.5 * diverged.case.t_final  # the planned horizon is far longer
    fig = figure(diverged)
    for ax in fig.axes:
        left, right = ax.get_xlim()
        # ends at the stop, with the 2 % margin that keeps the marker off the frame
        assert left == pytest.approx(0.0) and stop <= right <= 1.03 * stop
        marks = [ln for ln in ax.get_lines() if ln.get_gid() == "divergence"]
        assert marks and marks[0].get_xdata()[0] == pytest.approx(stop)
    notes = [t.get_text() for t in fig.texts if t.get_gid() == "divergence-note"]
    assert len(notes) == 1
    assert f"{stop:.4g} s" in notes[0] and "angle of attack" in notes[0]


def test_diverging_command_does_not_set_the_scale(diverged, mplcleanup):
    r = diverged.result
    fig = plots.figure_tracking(diverged)
    ax_phi, ax_de = fig.axes[2], fig.axes[3]
    peak_phi = float(np.max(np.abs(r["Phi_c_cmd"])))
    assert peak_phi > 1e5  # the run's own command, off any sensible scale
    # the axis shows the actuator band with half its width as margin
    lo, hi = diverged.params["Phi_min"], diverged.params["Phi_max"]
    pad = 0.5 * (hi - lo)
    assert ax_phi.get_ylim() == pytest.approx((lo - pad, hi + pad))
    lo_d, hi_d = (math.degrees(diverged.params[k]) for k in ("delta_e_min", "delta_e_max"))
    assert ax_de.get_ylim() == pytest.approx((1.5 * lo_d - 0.5 * hi_d, 1.5 * hi_d - 0.5 * lo_d))
    for ax in (ax_phi, ax_de):
        assert any(t.get_gid() == "off-scale" for t in ax.texts)


def test_completed_run_has_no_divergence_marks(completed, mplcleanup):
    fig = plots.figure_tracking(completed)
    for ax in fig.axes:
        assert ax.get_xlim()[1] == pytest.approx(completed.result.final_time)
        assert not [ln for ln in ax.get_lines() if ln.get_gid() == "divergence"]
    assert not [t for t in fig.texts if t.get_gid() == "divergence-note"]


def test_variants_figure_marks_where_runs_stopped(diverged, completed, mplcleanup):
    fig = plots.figure_variants([completed, diverged])
    assert fig.axes[0].get_xlim()[1] == pytest.approx(completed.result.final_time)
    stops = [ln for ln in fig.axes[0].get_lines() if ln.get_gid() == "divergence"]
    assert len(stops) == 1 and stops[0].get_xdata()[0] == pytest.approx(diverged.result.final_time)


def test_report_labels_both_final_errors(completed):
    lines = report._numbers_table([completed])
    header = lines[0]
    assert "V - V_cmd, against the step command" in header
    assert "e_V = V - V_d, against the prefiltered reference" in header
    cells = [c.strip() for c in lines[2].strip("|").split("|")]
    v_cmd, v_ref = float(cells[2]), float(cells[4])
    r = completed.result
    # (V - V_cmd) - (V - V_d) = V_d - V_cmd: what is left of the prefilter's transient
    leftover = float(r["V_d"][-1]) - (
        completed.trim_point.velocity + completed.case.delta_velocity
    )
    assert v_cmd - v_ref == pytest.approx(leftover, abs=2e-3)  # 3 decimals printed
    assert abs(leftover) > 1.0  # at 5 s the two are far apart: the labels matter


# --- rankings ---------------------------------------------------------------------------


def _run(controller, success, result="x", score=1.0, stop=None):
    return compare.Run(
        scenario="s", controller=controller, success=success, message="m",
        diverged_at=stop, result=result,
        metrics={"V_tracking": {"max_abs_error": score}, "h_tracking": {"max_abs_error": 0.0}},
        score=score if success else math.inf,
        design_seconds=0.0, run_seconds=0.0,
    )  # fmt: skip


def _comparison(runs):
    return compare.Comparison(
        scenarios=(), controllers=tuple(r.controller for r in runs), runs=tuple(runs),
        rankings={"s": compare._rank(runs)}, t_final=None, success=any(r.success for r in runs),
        message="", provenance={},
    )  # fmt: skip


def test_verdict_names_a_best_only_with_a_full_field():
    full = _comparison([_run("a", True, score=2.0), _run("b", True, score=1.0)])
    assert compare.verdict(full, "s")[0] == "b"
    unbuilt = _comparison([_run("a", True), _run("b", False, result=None)])
    best, text = compare.verdict(unbuilt, "s")
    assert best is None and "b could not be built" in text
    dead = _comparison([_run("a", False, stop=3.0), _run("b", False, stop=5.0)])
    best, text = compare.verdict(dead, "s")
    assert best is None and "no design survives" in text


def _cli(*args):
    return subprocess.run(
        [sys.executable, "-m", "fahvctl.cli", *args],
        capture_output=True, text=True, timeout=300, cwd=Path(__file__).parent,
    )  # fmt: skip


def test_no_design_survives_on_the_cli_and_in_the_report(tmp_path):
    out = tmp_path / "cmp"
    # the elevator sticks at 50 s and every design leaves the alpha band within ~6 s
    # (measured; test_designs_compare)
    res = _cli("compare", "--out", str(out), "--scenarios", "elevator-stuck",
               "--controllers", "lqr,slc", "--t-final", "60", "--no-progress")  # fmt: skip
    assert res.returncode == 1
    assert "best" not in res.stdout.replace("no best", "")
    assert "no design survives elevator-stuck" in res.stdout
    assert "no design survives" in res.stderr
    html = (out / "report.html").read_text()
    assert "no design survives elevator-stuck" in html
    # compare's provenance: argv and the --t-final override
    prov = json.loads((out / "provenance.json").read_text())
    assert prov["argv"][1:] == [
        "compare",
        "--out",
        str(out),
        "--scenarios",
        "elevator-stuck",
        "--controllers",
        "lqr,slc",
        "--t-final",
        "60",
        "--no-progress",
    ]
    assert prov["overrides"]["t_final"] == 60.0
    assert {"timestamp_utc", "platform", "versions", "git_commit"} <= set(prov)
    assert _cli("verify", str(out)).returncode == 0


def broken_design(trim_point, **options):
    """A design factory that cannot build its controller (a registry module:function spec)."""
    raise RuntimeError("no gains")


def test_a_design_that_fails_to_build_blocks_the_best(tmp_path, capsys):
    broken = f"{__name__}:broken_design"
    code = main(["compare", "--out", str(tmp_path / "cmp"), "--scenarios", "nominal",
                 "--controllers", f"lqr,{broken}", "--t-final", "5", "--no-progress"])  # fmt: skip
    out = capsys.readouterr().out
    assert code == 0  # lqr completed: the study ran
    assert "best in" not in out and f"{broken} could not be built" in out
    assert f"{broken} could not be built" in (tmp_path / "cmp" / "report.html").read_text()


@pytest.mark.parametrize(
    "flag, value, needle",
    [
        ("--controllers", ",", "empty list"),
        ("--controllers", "", "empty list"),
        ("--controllers", "lqr,", "empty name"),
        ("--controllers", "lqr,lqr", "more than once"),
        ("--controllers", "lqr, lqr", "more than once"),
        ("--scenarios", ",", "empty list"),
        ("--scenarios", "", "empty list"),
        ("--scenarios", "nominal,nominal", "more than once"),
    ],
)
def test_empty_or_repeated_lists_are_refused(tmp_path, capsys, flag, value, needle):
    code = main(["compare", "--out", str(tmp_path / "cmp"), flag, value, "--no-progress"])
    assert code == 2
    err = capsys.readouterr().err
    assert flag in err and needle in err
    assert not (tmp_path / "cmp").exists()


@pytest.mark.parametrize("kw", [
    {"controllers": []}, {"controllers": ["lqr", "lqr"]},
    {"scenarios": []}, {"scenarios": ["nominal", "nominal"]},
])  # fmt: skip
def test_library_refuses_them_too(kw):
    from fahvctl.errors import InputError

    with pytest.raises(InputError):
        compare.run_comparison(**kw, t_final=1.0, progress=False)
