"""The parameter-file physics check (fahvctl.model.sanity) and what it compiles.

The check evaluates the outputs at Python level (the compiled ``physics.outputs`` would be one
more compile on every cold start); these tests hold that the Python-level outputs are the
compiled ones, that an overflow still shows as non-finite, and that loading a parameter set
and trimming compile neither ``physics.outputs`` nor the allocating ``physics.rhs``.
"""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from fahvctl.model import layout, physics, sanity
from fahvctl.model.parameters import load_parameters


def test_python_outputs_are_the_compiled_outputs():
    vector = np.array(load_parameters("flexible").vector)
    outputs = sanity.python_outputs()
    points = list(sanity._grid(vector))
    assert len(points) == 72  # 3 V x 3 h x 2 alpha x 2 elevator x 2 Phi
    for x, u in points:
        expected = physics.outputs(x, u, vector)
        got = outputs(x, u, vector)
        assert got.shape == expected.shape == (physics.N_OUTPUTS,)
        # NumPy's scalar exp may differ from the compiled one in the last bit
        np.testing.assert_allclose(got, expected, rtol=1e-13, atol=0.0)


def test_python_outputs_overflow_to_inf_not_an_exception():
    vector = np.array(load_parameters("flexible").vector)
    vector[layout.PARAMETER_NAMES.index("CL_a")] = 1e308  # lift = qbar S CL_a alpha: inf
    x, u = next(sanity._grid(vector))
    with np.errstate(all="ignore"):
        y = sanity.python_outputs()(x, u, vector)
    assert not np.all(np.isfinite(y))
    assert sanity._worst(vector) == np.inf


def test_load_and_trim_compile_neither_outputs_nor_rhs():
    code = """
        import json
        import fahvctl as fc
        from fahvctl.model import physics
        tp = fc.trim(7710.0, 85000.0, 0.0, "flexible", throw=True)
        print(json.dumps({
            "success": bool(tp.success),
            "rhs_into": len(physics.rhs_into.signatures),
            "rhs": len(physics.rhs.signatures),
            "outputs": len(physics.outputs.signatures),
        }))
    """
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(code)],
        capture_output=True,
        text=True,
        timeout=600,
        check=False,
        cwd=Path(__file__).parent,  # not the repository root: its fahvctl/ would shadow
    )
    assert done.returncode == 0, done.stderr
    found = json.loads(done.stdout.strip().splitlines()[-1])
    assert found == {"success": True, "rhs_into": 1, "rhs": 0, "outputs": 0}
