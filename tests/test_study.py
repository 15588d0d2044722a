"""The seed study and the sample-time study, end to end on short horizons; CLI exit codes."""

import json

import numpy as np
import pytest

from fahvctl.cli import main
from fahvctl.sim.results import SimulationResult
from fahvctl.studies import seed as study


@pytest.fixture(scope="module")
def seed_out(tmp_path_factory):
    out = tmp_path_factory.mktemp("seed")
    code = main(
        ["study", "seed", "--out", str(out), "--t-final", "120", "--compare-model", "none"]
    )
    assert code == 0
    return out


def test_seed_study_writes_everything(seed_out):
    names = (
        "fig1_tracking_inputs.png",
        "fig2_flight_states.png",
        "fig3_sliding_adaptive.png",
        "fig4_flexible_modes.png",
        "fig6_regularization.png",
        "metrics.json",
        "report.md",
        "design.toml",
    )
    for name in names:
        assert (seed_out / name).stat().st_size > 0, name
    doc = json.loads((seed_out / "metrics.json").read_text())
    assert set(doc["cases"]) == {"flexible-paper", "flexible-calibrated"}
    prov = doc["provenance"]
    assert prov["design_sha256"] and prov["fahvctl_version"]
    assert prov["parameter_sets"]["flexible-paper"]["illustrative"] is True
    head = doc["cases"]["flexible-paper"]
    assert head["claims"] and all({"name", "holds", "criterion"} <= set(c) for c in head["claims"])
    report = (seed_out / "report.md").read_text()
    assert "ILLUSTRATIVE" in report
    assert "s_regularization" in report and "theta_hat against the paper" in report
    assert "second-order prefilter" in report
    res = SimulationResult.load(seed_out / "timeseries" / "flexible-paper.npz")
    assert res.success and res.final_time == pytest.approx(120.0)


def test_seed_claims_are_decided_by_the_data(seed_out):
    doc = json.loads((seed_out / "metrics.json").read_text())
    for case in doc["cases"].values():
        conv = next(c for c in case["claims"] if c["name"].startswith("V and h converge"))
        final_v = case["metrics"]["V_tracking"]["final_error"]
        # The claim's verdict must follow its own criterion on the recorded numbers.
        if abs(final_v) > 1.0:
            assert conv["holds"] is False


def test_sample_time_study_short(tmp_path):
    code = main(["study", "sample-time", "--out", str(tmp_path), "--t-final", "20",
                 "--sample-times-ms", "2,1", "--variants", "calibrated"])  # fmt: skip
    assert code == 0
    doc = json.loads((tmp_path / "sample_time.json").read_text())
    assert [r["sample_time_s"] for r in doc["rows"]] == [2e-3, 1e-3]
    assert (tmp_path / "sample_time.png").stat().st_size > 0


def test_sample_time_rows_computed_from_runs():
    base = study.seed_case("flex", t_final=10.0, chain_offset="trim")
    results = study.run_cases(study.sample_time_cases(base, (1e-3,)), progress=None)
    (row,) = study.sample_time_table(results, window=5.0)
    res = results[0].result
    w = res.time >= res.time[-1] - 5.0
    e = res["V"][w] - res["V_d"][w]
    # Oracle: the RMS recomputed directly from the recorded signals.
    assert row["rms_e_V"] == pytest.approx(float(np.sqrt(np.mean(e * e))), rel=1e-12)


@pytest.mark.parametrize(
    ("argv", "needle"),
    [
        (["--design", "no-such-design.toml"], "no-such-design"),
        (["--model", "no-such-model"], "no-such-model"),
        (["--t-final", "-5"], "t-final"),
    ],
)
def test_bad_input_exits_2(tmp_path, capsys, argv, needle):
    code = main(["study", "seed", "--out", str(tmp_path)] + argv)
    assert code == 2
    err = capsys.readouterr().err
    assert needle in err and "Traceback" not in err


def test_diverging_case_is_reported_not_raised():
    # The paper's law on the rigid set leaves the fits' alpha range early (see the report).
    cr = study.run_case(study.seed_case("rigid", model="parker2007-rigid", t_final=30.0))
    assert not cr.result.success
    assert "diverged at t =" in cr.result.message
    conv = cr.claims[0]
    assert conv.holds is False and "diverged" in conv.evidence
