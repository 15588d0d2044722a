"""The layout-and-registry change moved code, not numbers: the seed study's metrics equal the
ones recorded before it (``fixtures/seed_metrics_before_layout.json``, written by
``fahvctl study seed`` at commit 46b454a)."""

import json
from pathlib import Path

import pytest
from metrics_compare import differences

from fahvctl.studies import seed as study

FIXTURE = Path(__file__).with_name("fixtures") / "seed_metrics_before_layout.json"
RTOL = 1e-9  # floating-point noise; the change itself reproduced them bit for bit


@pytest.fixture(scope="module")
def before():
    return json.loads(FIXTURE.read_text())


@pytest.fixture(scope="module")
def after():
    cases = study.seed_cases()
    sweep = study.regularization_cases(cases[0])
    results = study.run_cases(cases + sweep, progress=None)
    return results[: len(cases)], results[len(cases) :]


def _json(obj):
    """As metrics.json stores it: non-finite numbers become null."""
    if isinstance(obj, dict):
        return {k: _json(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_json(v) for v in obj]
    if isinstance(obj, float) and obj != obj:
        return None
    return obj


def _record(summary):
    # the case description changed shape (a scenario and a controller); its results did not
    return {k: summary[k] for k in ("success", "message", "metrics", "claims")}


def test_seed_cases_match_the_recorded_metrics(before, after):
    cases, _ = after
    assert sorted(cr.case.label for cr in cases) == sorted(before["cases"])
    for cr in cases:
        want = {k: before["cases"][cr.case.label][k] for k in ("success", "message", "metrics")}
        want["claims"] = before["cases"][cr.case.label]["claims"]
        diff = differences(want, _json(json.loads(json.dumps(_record(cr.summary())))), rtol=RTOL)
        assert not diff, f"{cr.case.label}: {diff[:5]}"


def test_regularization_sweep_matches_the_recorded_metrics(before, after):
    _, sweep = after
    got = {cr.case.label: _json(json.loads(json.dumps(cr.summary()["metrics"]))) for cr in sweep}
    diff = differences(before["regularization_sweep"], got, rtol=RTOL)
    assert not diff, diff[:5]


def test_the_comparison_can_fail():
    # the comparison is not vacuous: a change in the fifth significant digit is caught
    assert differences({"a": [1.0, {"b": 2.0}]}, {"a": [1.0, {"b": 2.00002}]}, rtol=RTOL)
    assert differences({"a": "x"}, {"a": "y"})
    assert differences({"a": 1.0}, {})
