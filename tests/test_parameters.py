"""Parameter files: loading, provenance, error messages, and the flexible set's sizing."""

import math
import tomllib
from importlib import resources

import numpy as np
import pytest

from fahvctl import load_parameters, trim
from fahvctl.model import layout, physics
from fahvctl.model.parameters import STATUSES, ParameterError, builtin_sets


def _text(name):
    return (resources.files("fahvctl.model") / "data" / f"{name}.toml").read_text()


def test_builtin_sets_load(rigid, flexible):
    assert set(builtin_sets()) >= {"parker2007-rigid", "flexible"}
    assert rigid["mass"] == 300.0
    assert flexible.illustrative and "ILLUSTRATIVE" in flexible.label()
    assert not rigid.illustrative
    assert rigid.absent_sections == ("canard", "coupling")


def test_layout_constants_match_names():
    # Oracle: the index constants are the positions in PARAMETER_NAMES.
    for i, name in enumerate(layout.PARAMETER_NAMES):
        assert getattr(layout, name.upper()) == i
    # physics._modal_force reads each mode's 8 coefficients as one contiguous block.
    for i in (1, 2, 3):
        block = [f"N{i}_{k}" for k in ("a2", "a", "de", "dc", "0", "eta1", "eta2", "eta3")]
        start = getattr(layout, f"N{i}_A2")
        assert list(layout.PARAMETER_NAMES[start : start + 8]) == block


def test_every_coefficient_has_provenance(flexible):
    doc = tomllib.loads(_text("flexible"))
    for section in layout.SECTIONS:
        for name, entry in doc[section].items():
            assert entry["status"] in STATUSES, name
            assert entry["source"].strip(), name
            assert entry["units"] is not None, name
    # Everything not publicly available is marked illustrative (docs/model.md s3.4).
    for section in ("canard", "coupling"):
        assert all(e["status"] == "illustrative" for e in doc[section].values())


def test_flexible_rigid_coefficients_identical_to_parker(rigid, flexible):
    # The flexible set must reuse the confirmed rigid coefficients exactly.
    for name in layout.SECTIONS["rigid"] + layout.SECTIONS["engine"] + layout.SECTIONS["limits"]:
        assert flexible[name] == rigid[name], name
        assert flexible.coefficients[name].status == rigid.coefficients[name].status


def test_flexible_canard_cancels_elevator_lift(flexible):
    # k_ec = -C_L^de / C_L^dc (docs/model.md s2.4) to the 5 digits written in the file.
    assert flexible["k_ec"] == pytest.approx(-flexible["CL_de"] / flexible["CL_dc"], rel=1e-5)


def test_flexible_coupling_sizing(flexible):
    """The documented sizing: elastic terms change L, D, T (and C_M's alpha part) by a few
    percent at the Mach 8 / 85 kft trim, and the trimmed deflections are small."""
    tp = trim(7846.4, 85000.0, 0.0, flexible)
    assert tp.success
    y = tp.outputs()
    y0 = physics.outputs(tp.states, tp.inputs, flexible.with_coupling_zeroed().vector)
    idx = {n: physics.OUTPUT_NAMES.index(n) for n in ("lift", "drag", "thrust", "pitch_moment")}
    for name in ("lift", "drag", "thrust"):
        change = abs(y[idx[name]] - y0[idx[name]]) / abs(y0[idx[name]])
        assert 0.01 < change < 0.06, (name, change)  # "a few percent" (file header)
    qsc = y[physics.OUTPUT_NAMES.index("dynamic_pressure")] * flexible["reference_area"]
    qsc *= flexible["mean_chord"]
    a = tp.alpha
    cm_alpha = qsc * (flexible["CM_a2"] * a * a + flexible["CM_a"] * a + flexible["CM_0"])
    change = abs(y[idx["pitch_moment"]] - y0[idx["pitch_moment"]]) / abs(cm_alpha)
    assert 0.01 < change < 0.06, change
    assert np.all(np.abs(tp.eta) < 0.5)  # small modal deflections


def _write(tmp_path, text):
    path = tmp_path / "custom.toml"
    path.write_text(text)
    return path


def test_user_file_by_path(tmp_path):
    path = _write(tmp_path, _text("parker2007-rigid").replace('"parker2007-rigid"', '"mine"'))
    p = load_parameters(path)
    assert p.name == "mine" and p.origin == str(path)
    assert len(p.sha256) == 64


@pytest.mark.parametrize(
    ("mutate", "key", "problem"),
    [
        (lambda t: t.replace("mass = {", "mas = {"), "rigid.mas", "unknown coefficient"),
        (lambda t: t.replace("CL_a = {", "# CL_a = {"), "rigid.CL_a", "missing coefficient"),
        (
            lambda t: t.replace("value = 300.0", 'value = "300"'),
            "rigid.mass.value",
            "must be a number",
        ),
        (lambda t: t.replace("value = 300.0", "value = nan"), "rigid.mass.value", "finite"),
        (lambda t: t.replace("value = 300.0", "value = inf"), "rigid.mass.value", "finite"),
        (lambda t: t.replace("value = 300.0", "value = -300.0"), "rigid.mass.value", "positive"),
        (
            lambda t: t.replace('status = "confirmed"', 'status = "guess"', 1),
            "rigid.mass.status",
            "must be one of",
        ),
        (lambda t: t + "\n[extra]\nx = 1\n", "extra", "unknown section"),
        (lambda t: t.replace("[engine]", "[engin]"), "engin", "unknown section"),
        (lambda t: t.replace("units = ", "unit = ", 1), "rigid.mass.unit", "unknown field"),
        (lambda t: t + "\nmass = = 3\n", "", "not valid TOML"),
        (lambda t: t.replace("[rigid]", "[rigid]\nmass = 1.0", 1), "", "not valid TOML"),
    ],
)
def test_bad_file_names_file_key_problem(tmp_path, mutate, key, problem):
    path = _write(tmp_path, mutate(_text("parker2007-rigid")))
    with pytest.raises(ParameterError) as info:
        load_parameters(path)
    err = info.value
    assert err.path == str(path)
    assert str(path) in str(err)
    assert problem in str(err)
    if key:
        assert err.key == key


def test_typo_suggestion(tmp_path):
    path = _write(tmp_path, _text("parker2007-rigid").replace("gravity = {", "gravty = {"))
    with pytest.raises(ParameterError, match="did you mean 'gravity'"):
        load_parameters(path)


def test_missing_file_and_unknown_name():
    with pytest.raises(ParameterError, match="no such file"):
        load_parameters("no-such-set")


def test_vector_is_frozen_and_variants(flexible):
    with pytest.raises(ValueError):
        flexible.vector[0] = 1.0
    d = flexible.design_model()
    assert d.variant == "design"
    assert d.vector[layout.FLAG_FLEX_FORCES] == 0.0
    assert d.vector[layout.FLAG_ELEVATOR_LIFT_DRAG] == 0.0
    assert flexible.vector[layout.FLAG_FLEX_FORCES] == 1.0
    changed = flexible.with_values(mass=310.0)
    assert changed["mass"] == 310.0 and flexible["mass"] == 300.0
    assert changed.provenance()["overrides"] == {"mass": 310.0}
    with pytest.raises(KeyError):
        flexible.with_values(not_a_key=1.0)
    assert math.isfinite(changed["mass"])
