"""Matched-model verification: with the truth plant made the controller's design model
(``truth = "design-model"``), the seed's law must track exactly (docs/smc-analysis.md s1)."""

import json

import numpy as np
import pytest

from fahvctl.cli import main
from fahvctl.model.parameters import load_parameters
from fahvctl.model.truth import truth_names, truth_parameters
from fahvctl.studies import seed as study
from fahvctl.studies.scenarios import ScenarioError, load_scenario


@pytest.fixture(scope="module")
def matched():
    return study.run_case(study.seed_case("matched", truth="design-model"))


def test_truth_resolution_is_one_table():
    flex = load_parameters("flexible")
    assert truth_names()[0] == "full"
    assert truth_parameters(flex, "full").variant == "full"
    design = truth_parameters(flex, "design-model")
    assert design.variant == "design"
    # Same coefficients, only the design-model flags differ.
    assert np.array_equal(design.vector, flex.design_model().vector)
    with pytest.raises(ValueError, match="known: full, design-model"):
        truth_parameters(flex, "first-principles-typo")


def test_paper_law_tracks_exactly_when_the_truth_is_its_design_model(matched):
    res = matched.result
    assert res.success and matched.params.variant == "design"
    t = np.asarray(res.time)
    last = t >= t[-1] - 50.0
    e_v = np.asarray(res["V"])[last] - np.asarray(res["V_d"])[last]
    e_h = np.asarray(res["h"])[last] - np.asarray(res["h_d"])[last]
    # Oracle: with no model mismatch the law's derivative chain is exact, so the finite-time
    # surfaces drive e to zero up to rounding (1e-12 ft/s measured); 1e-6 is the bound.
    assert np.max(np.abs(e_v)) <= 1e-6
    assert np.max(np.abs(e_h)) <= 1e-6


def test_full_truth_does_not_track_exactly():
    # The same bound must fail with the mismatch present, or the matched test proves nothing.
    cr = study.run_case(study.seed_case("full", t_final=60.0))
    t = np.asarray(cr.result.time)
    last = t >= t[-1] - 10.0
    e_v = np.asarray(cr.result["V"])[last] - np.asarray(cr.result["V_d"])[last]
    assert np.max(np.abs(e_v)) > 1.0


def test_scenario_truth_key(tmp_path):
    src = open(load_scenario("seed-fault").origin, encoding="utf-8").read()
    model = 'model = "flexible"'
    good = tmp_path / "matched.toml"
    good.write_text(src.replace(model, model + '\ntruth = "design-model"'))
    assert load_scenario(good).truth_parameters().variant == "design"
    bad = tmp_path / "bad.toml"
    bad.write_text(src.replace(model, model + '\ntruth = "matched"'))
    with pytest.raises(ScenarioError, match="maneuver.truth"):
        load_scenario(bad)


def test_simulate_truth_option(capsys):
    argv = ["simulate", "--controller", "afts-smc", "--velocity", "7710", "--t-final", "60",
            "--json"]  # fmt: skip
    assert main(argv + ["--truth", "design-model"]) == 0
    matched = json.loads(capsys.readouterr().out)
    assert main(argv) == 0
    full = json.loads(capsys.readouterr().out)
    # Oracle: exact tracking with the matched truth (as above); the full truth misses by
    # several ft/s at 60 s (the chain bias), so the option demonstrably changes the plant.
    assert abs(matched["final_e_V"]) <= 1e-6 and abs(matched["final_e_h"]) <= 1e-6
    assert abs(full["final_e_V"]) > 1.0


def test_simulate_rejects_unknown_truth(capsys):
    assert main(["simulate", "--truth", "nope"]) == 2
    err = capsys.readouterr().err
    assert "--truth" in err and "Traceback" not in err
