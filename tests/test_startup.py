"""Start-up: which heavy modules each path imports, and the lazily built CLI parser.

Not timed tests (the machine's speed varies): they check ``sys.modules`` in a fresh process
and compare the lazily built parser's help texts with the complete parser's.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from fahvctl import cli

HEAVY = ("control", "matplotlib", "cvxpy", "pandas")
"""Modules the first seed-run result must not import (python-control alone is ~1 s, because
it imports matplotlib.pyplot)."""

_MODULES = """
    import json, sys
    heavy = {heavy!r}
    print(json.dumps({{
        "heavy": [m for m in heavy if m in sys.modules],
        "commands": sorted(m for m in sys.modules if m.startswith("fahvctl.commands.")),
        "extra": {extra},
    }}))
"""


def _fresh(body: str, heavy: tuple[str, ...], extra: str) -> dict:
    """Run ``body`` in a fresh interpreter, then report which of ``heavy`` and which command
    modules it imported, and the value of the expression ``extra``."""
    code = textwrap.dedent(body) + textwrap.dedent(_MODULES.format(heavy=heavy, extra=extra))
    done = subprocess.run(
        [sys.executable, "-c", code],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        cwd=Path(__file__).parent,  # not the repository root: its fahvctl/ would shadow
    )
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_seed_run_path_imports_no_heavy_module():
    # the seed paper's headline run, the way a user writes it: trim, a design from the
    # registry, the prefiltered reference, the E1 = E2 = 0.7 fault, simulate, metrics
    code = """
        import fahvctl as fc
        from fahvctl.sim.actuators import loss_of_effectiveness
        from fahvctl.sim.metrics import summarize
        from fahvctl.sim.references import prefilter_reference

        tp = fc.trim(7710.0, 85000.0, 0.0, "flexible", throw=True)
        ctrl = fc.designs.create("afts-smc", tp)
        ref = prefilter_reference(7710.0, 85000.0, delta_velocity=100.0, delta_altitude=1000.0)
        act = loss_of_effectiveness(tp.params, effectiveness=(0.7, 0.7), t_fault=100.0)
        res = fc.simulate(tp.params, ctrl, ref, x0=tp, t_final=1.0, actuator=act)
        summary = summarize(res)
    """
    found = _fresh(code, HEAVY, "bool(res.success)")
    assert found["extra"] is True  # the run itself worked (else the check means nothing)
    assert found["heavy"] == []


def test_import_fahvctl_is_light():
    # `import fahvctl` (and so `fahvctl --help`) needs neither the trim's scipy.optimize nor
    # numba; the names load on first use
    found = _fresh("import fahvctl as fc\n", HEAVY + ("numba", "scipy"), "fc.trim.__module__")
    assert found["heavy"] == []
    assert found["extra"] == "fahvctl.model.trim"


def test_public_api_still_loads_python_control_on_demand():
    code = """
        import sys
        import fahvctl as fc
        tp = fc.trim(7710.0, 85000.0, 0.0, "flexible", throw=True)
        lin = fc.linearize(fc.plant_system(tp.params), tp)
    """
    found = _fresh(code, HEAVY, "lin.system.nstates")
    assert found["extra"] == 13  # the plant's 13 states
    assert "control" in found["heavy"]


@pytest.mark.parametrize("argv", [["designs"], ["study", "seed", "--help"], ["--help"]])
def test_cli_imports_only_the_command_it_runs(argv):
    code = f"""
        import contextlib, io, sys
        from fahvctl.cli import main
        with contextlib.redirect_stdout(io.StringIO()):
            code = main({argv!r})
    """
    found = _fresh(code, HEAVY + ("numba",), "code")
    assert found["extra"] == 0
    assert found["heavy"] == []
    expected = [] if argv[0].startswith("-") else [f"fahvctl.commands.{argv[0]}"]
    # command modules may import the shared helpers and their own parts (a command CMD
    # split over fahvctl.commands.CMD_<part> modules), never another command
    helpers = {"fahvctl.commands.checks", "fahvctl.commands.common"}
    own = tuple(f"{e}_" for e in expected)
    assert [m for m in found["commands"] if m not in helpers and not m.startswith(own)] == expected


def _help(parser, argv) -> str:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), pytest.raises(SystemExit):
        parser.parse_args(argv)
    return out.getvalue()


def test_lazy_parser_help_equals_full_parser_help():
    full = cli.build_parser()
    assert _help(cli.build_parser(load=[]), ["--help"]) == _help(full, ["--help"])
    for name in cli.COMMANDS:
        lazy = cli.build_parser(load=[name])
        assert _help(lazy, [name, "--help"]) == _help(full, [name, "--help"]), name


def test_command_table_help_is_the_module_help():
    # COMMANDS repeats each module's help line so that --help needs no import; a drift
    # would show only in the lazy listing
    full = cli.build_parser()
    (sub,) = [a for a in full._actions if a.dest == "command"]
    registered = {c.dest: c.help for c in sub._choices_actions}
    assert registered == dict(cli.COMMANDS)


@pytest.mark.parametrize(
    "argv, command",
    [
        (["designs"], "designs"),
        (["--version"], None),
        (["study", "seed"], "study"),
        (["-h", "trim"], "trim"),
        (["--", "trim"], "trim"),
        (["bogus", "trim"], None),
        ([], None),
    ],
)
def test_command_in(argv, command):
    assert cli._command_in(argv) == command
