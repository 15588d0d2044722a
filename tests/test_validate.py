"""The design-file loader (errors, fuzzing) and ``fahvctl validate`` (exit codes, output).

Oracles: the seed's Table 1 (values in the shipped file), the validator's exit-code contract
(0 pass, 1 a failed check, 2 a bad file), and for the fuzzing the contract that the loader
raises nothing but DesignError.
"""

import json
import re
import shutil
import subprocess
import tomllib
from fractions import Fraction
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from fahvctl.cli import main
from fahvctl.designs.smc_design import SCHEMA, DesignError, load_design, loads_design

DESIGN = Path(load_design("wang2013").origin.removeprefix("builtin:"))
TEXT = (Path(__file__).resolve().parents[1] / "designs" / "wang2013.toml").read_text()


def _edit(text, key, new_line):
    """Replace the line assigning `key` (first match) by `new_line` ('' deletes it)."""
    pattern = re.compile(rf"^{re.escape(key)} = .*$", re.M)
    assert pattern.search(text), key
    return pattern.sub(new_line, text, count=1)


def _write(tmp_path, text, name="design.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


# --- the shipped design --------------------------------------------------------------------


def test_shipped_design_is_table1():
    d = load_design("wang2013")
    # oracle: Table 1 of the seed paper
    assert (d.l1V, d.l2V, d.l3V) == (10, 15, 15)
    assert (d.l1h, d.l2h, d.l3h, d.l4h) == (15, 25, 20, 10)
    assert d.exponents_V == (Fraction(1, 2), Fraction(3, 5), Fraction(3, 4))
    assert d.exponents_h == (Fraction(3, 7), Fraction(1, 2), Fraction(3, 5), Fraction(3, 4))
    assert (d.tau, d.kV, d.kh) == (0.7, 10, 10)
    assert (d.velocity, d.altitude) == (7710.0, 85000.0)
    # the repository copy and the installed copy are the same file
    assert loads_design(TEXT) == loads_design(TEXT) and load_design("wang2013").sha256 == (
        loads_design(TEXT).sha256
    )


def test_every_schema_key_is_in_the_shipped_file():
    doc = tomllib.loads(TEXT)
    for f in SCHEMA:
        assert f.key in doc[f.section], f"{f.section}.{f.key} missing from wang2013.toml"


def test_every_shipped_value_carries_a_comment():
    """Each key outside [meta] and [operating_point] has a comment on its line or above it."""
    lines = TEXT.splitlines()
    skip = {"name", "description", "source", "model", "velocity", "altitude", "gamma"}
    for i, line in enumerate(lines):
        m = re.match(r"^(\w+) = ", line)
        if m and m.group(1) not in skip:
            assert "#" in line or lines[i - 1].startswith("#"), f"no comment for {m.group(1)}"


# --- loader errors -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "line", "needle"),
    [
        ("l2V", "", "velocity_surface.l2V: missing"),
        ("l2V", 'l2V = "fifteen"', "velocity_surface.l2V: must be a number"),
        ("l2V", "l2V = true", "velocity_surface.l2V: must be a number"),
        ("l2V", "l2V = nan", "velocity_surface.l2V: must be finite"),
        ("tau", "tau = inf", "reaching_law.tau: must be finite"),
        ("a1h", 'a1h = "three sevenths"', "altitude_surface.a1h: must be a number or a fraction"),
        ("a1h", 'a1h = "3/0"', "altitude_surface.a1h: not a valid fraction"),
        ("a1h", "a1h = [3, 7]", "altitude_surface.a1h: must be a number or a fraction"),
        ("model", "model = 3", "operating_point.model: must be a string"),
        (
            "l2V",
            "l2V = 15.0\nlv3 = 15.0",
            "velocity_surface.lv3: unknown key (did you mean 'l3V'?)",
        ),
        ("kV", "kV = 10.0\ntau_ = 0.7", "reaching_law.tau_: unknown key (did you mean 'tau'?)"),
        (
            "p0",
            "p0 = 0.1\nkV = 10.0",
            "adaptation.kV: unknown key ('kV' belongs in [reaching_law])",
        ),
    ],
)
def test_loader_error_names_file_and_key(tmp_path, key, line, needle):
    path = _write(tmp_path, _edit(TEXT, key, line))
    with pytest.raises(DesignError) as info:
        load_design(path)
    assert str(path) in str(info.value) and needle in str(info.value)
    assert "\n" not in str(info.value)


def test_loader_whole_file_errors(tmp_path):
    with pytest.raises(DesignError, match="cannot read"):
        load_design(tmp_path / "nope.toml")
    with pytest.raises(DesignError, match="not valid TOML"):
        loads_design("[meta\nname = 1")
    with pytest.raises(DesignError, match="not UTF-8"):
        loads_design(b"\xff\xfe")
    with pytest.raises(DesignError, match="missing section"):
        loads_design(re.sub(r"^\[adaptation\].*?(?=^\[)", "", TEXT, flags=re.S | re.M))
    with pytest.raises(DesignError, match=r"unknown section \(did you mean 'adaptation'\?\)"):
        loads_design(TEXT.replace("\n[adaptation]", "\n[adaptaton]"))
    # optional section absent: values become None
    no_lyap = re.sub(r"^\[lyapunov\].*?(?=^\[)", "", TEXT, flags=re.S | re.M)
    d = loads_design(no_lyap)
    assert d.beta0 is None and d.sV0 is None


# --- fuzzing: never anything but DesignError ------------------------------------------------

_scalars = st.one_of(
    st.booleans(),
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=30),
    st.sampled_from(["3/7", "1/0", "0.75", "-3/4", " 3 / 7 ", "1e400", "9" * 70, "nan"]),
)
_values = st.recursive(
    _scalars,
    lambda inner: st.one_of(
        st.lists(inner, max_size=3), st.dictionaries(st.text(max_size=8), inner, max_size=3)
    ),
    max_leaves=8,
)
_keys = st.one_of(
    st.sampled_from([f.key for f in SCHEMA] + [f.section for f in SCHEMA]), st.text(max_size=10)
)


def _toml_value(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if v != v:
            return "nan"
        if v in (float("inf"), float("-inf")):
            return "inf" if v > 0 else "-inf"
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    return "{" + ", ".join(f"{json.dumps(k)} = {_toml_value(x)}" for k, x in v.items()) + "}"


def _dump(doc):
    out = []
    for section, table in doc.items():
        if isinstance(table, dict):
            out.append(f"[{json.dumps(section)}]")
            out += [f"{json.dumps(k)} = {_toml_value(v)}" for k, v in table.items()]
        else:
            out.insert(0, f"{json.dumps(section)} = {_toml_value(table)}")
    return "\n".join(out) + "\n"


def _must_be_clean(text_or_bytes):
    try:
        loads_design(text_or_bytes, origin="fuzz.toml")
    except DesignError as exc:
        assert str(exc).startswith("fuzz.toml: ") and "\n" not in str(exc)


@given(st.text(max_size=300))
@settings(max_examples=300, deadline=None)
def test_fuzz_random_text(text):
    _must_be_clean(text)


@given(st.binary(max_size=200))
@settings(max_examples=150, deadline=None)
def test_fuzz_random_bytes(data):
    _must_be_clean(data)


@given(
    st.dictionaries(
        _keys, st.one_of(st.dictionaries(_keys, _values, max_size=6), _scalars), max_size=6
    )
)
@settings(max_examples=300, deadline=None)
def test_fuzz_random_documents(doc):
    _must_be_clean(_dump(doc))


@given(st.data())
@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_fuzz_mutations_of_the_valid_file(data):
    doc = tomllib.loads(TEXT)
    for _ in range(data.draw(st.integers(1, 3))):
        section = data.draw(st.sampled_from(sorted(doc)))
        table = doc[section]
        action = data.draw(st.sampled_from(["delete", "retype", "add", "rename", "drop_section"]))
        if action == "drop_section":
            del doc[section]
            continue
        if not isinstance(table, dict) or not table:
            continue
        key = data.draw(st.sampled_from(sorted(table)))
        if action == "delete":
            del table[key]
        elif action == "retype":
            table[key] = data.draw(_values)
        elif action == "add":
            table[data.draw(_keys)] = data.draw(_values)
        else:
            table[key + data.draw(st.text(min_size=1, max_size=2))] = table.pop(key)
    _must_be_clean(_dump(doc))
    # and raw character mutations of the text
    pos = data.draw(st.integers(0, len(TEXT) - 1))
    _must_be_clean(TEXT[:pos] + data.draw(st.text(max_size=3)) + TEXT[pos + 1 :])


# --- fahvctl validate ------------------------------------------------------------------------


def test_cli_valid_design_exit_0(capsys):
    assert main(["validate", "wang2013"]) == 0
    out = capsys.readouterr().out
    assert (
        "all checks pass" in out
        and "hurwitz.velocity.monic" in out
        and "trim.B_conditioning" in out
    )


def test_cli_json(capsys):
    assert main(["validate", str(DESIGN) if DESIGN.is_file() else "wang2013", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["passed"] is True
    assert all(
        set(c) == {"name", "passed", "value", "requirement", "message"} for c in doc["checks"]
    )
    names = [c["name"] for c in doc["checks"]]
    assert "hurwitz.velocity.printed" in names and "finite_time.reaching_time" in names


@pytest.mark.parametrize(
    ("edits", "failing", "key"),
    [
        (
            {"l1V": "l1V = 100.0", "l2V": "l2V = 1.0", "l3V": "l3V = 1.0"},
            "hurwitz.velocity.monic",
            "l1V",
        ),
        ({"a2h": 'a2h = "0.55"'}, "exponents.altitude.recursion", "a2h"),
        ({"tau": "tau = 1.3"}, "reaching_law.tau", "reaching_law.tau"),
        ({"tau": "tau = 0.0"}, "reaching_law.tau", "reaching_law.tau"),
        ({"kh": "kh = -10.0"}, "positive.kh", "reaching_law.kh"),
        ({"p1": "p1 = -1.0"}, "positive.p1", "adaptation.p1"),
        (
            {"a3V": 'a3V = "2/5"', "a2V": 'a2V = "1/4"', "a1V": 'a1V = "2/11"'},
            "exponents.velocity.top_range",
            "velocity_surface.a3V",
        ),
        ({"eps_h": "eps_h = 1.5"}, "exponents.altitude.eps_range", "altitude_surface.eps_h"),
        ({"delta0": "delta0 = 0.5"}, "lyapunov.delta0", "lyapunov.delta0"),
        ({"beta0": "beta0 = 1.0"}, "lyapunov.beta0", "lyapunov.beta0"),
        (
            {"velocity": "velocity = 2000.0", "altitude": "altitude = 100000.0"},
            "trim.residual",
            "V = 2000",
        ),
    ],
)  # fmt: skip
def test_cli_failing_checks_exit_1(tmp_path, capsys, edits, failing, key):
    text = TEXT
    for k, line in edits.items():
        text = _edit(text, k, line)
    path = _write(tmp_path, text)
    assert main(["validate", str(path), "--json"]) == 1
    captured = capsys.readouterr()
    doc = json.loads(captured.out)
    assert doc["passed"] is False
    bad = {c["name"]: c for c in doc["checks"] if not c["passed"]}
    assert failing in bad, sorted(bad)
    assert key in bad[failing]["message"]
    assert failing in captured.err


def test_cli_printed_condition_is_reported_not_failed(tmp_path, capsys):
    text = _edit(_edit(_edit(TEXT, "l1V", "l1V = 100.0"), "l2V", "l2V = 1.0"), "l3V", "l3V = 1.0")
    assert main(["validate", str(_write(tmp_path, text))]) == 1
    out = capsys.readouterr().out
    assert re.search(r"^FAIL\s+hurwitz\.velocity\.monic", out, re.M)
    assert re.search(
        r"^INFO\s+hurwitz\.velocity\.printed.*holds, while the monic test FAILS", out, re.M
    )


@pytest.mark.parametrize(
    ("key", "line", "named"),
    [
        ("l2V", "", "velocity_surface.l2V"),
        ("l2V", 'l2V = "x"', "velocity_surface.l2V"),
        ("l2V", "l2V = 15.0\nl2v = 1.0", "velocity_surface.l2v"),
        ("tau", "tau = nan", "reaching_law.tau"),
    ],
)
def test_cli_malformed_exit_2(tmp_path, capsys, key, line, named):
    path = _write(tmp_path, _edit(TEXT, key, line))
    assert main(["validate", str(path)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err
    assert str(path) in err and named in err


def test_cli_missing_file_and_bad_model_exit_2(tmp_path, capsys):
    assert main(["validate", str(tmp_path / "absent.toml")]) == 2
    assert "cannot read" in capsys.readouterr().err
    path = _write(tmp_path, _edit(TEXT, "model", 'model = "no-such-set"'))
    assert main(["validate", str(path)]) == 2
    # issue 9: ParameterError is an InputError now (no CLI special case, no "parameter file
    # error" prefix); the one-line message still names the set and the problem.
    err = capsys.readouterr().err
    assert "no-such-set" in err and "not a built-in set" in err and err.count("\n") == 1


def test_cli_relative_model_path(tmp_path, capsys):
    """A model path in the design resolves relative to the design file."""
    from importlib import resources

    src = resources.files("fahvctl.model") / "data" / "flexible.toml"
    (tmp_path / "vehicle.toml").write_bytes(src.read_bytes())
    path = _write(tmp_path, _edit(TEXT, "model", 'model = "vehicle.toml"'))
    assert main(["validate", str(path), "--json"]) == 0


def test_installed_script_exit_codes(tmp_path):
    exe = shutil.which("fahvctl")
    if exe is None:
        pytest.skip("the fahvctl script is not on PATH")
    ok = subprocess.run([exe, "validate", "wang2013", "--no-trim"], capture_output=True, text=True)
    assert ok.returncode == 0, ok.stderr
    bad = _write(tmp_path, _edit(TEXT, "l2V", 'l2V = "x"'))
    res = subprocess.run([exe, "validate", str(bad)], capture_output=True, text=True)
    assert res.returncode == 2 and "Traceback" not in res.stderr
