"""The design registry, the one-call controller contract and plain-Python controllers."""

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import fahvctl as fc
from fahvctl.designs import registry
from fahvctl.designs import statefeedback as law
from fahvctl.errors import InputError
from fahvctl.model import physics
from fahvctl.model import signals as model_signals
from fahvctl.sim import signals as sim_signals
from fahvctl.sim.controllers import Controller, controller_function
from fahvctl.studies.scenarios import load_scenario

PLUGINS = Path(__file__).with_name("plugins")


@pytest.fixture(scope="module")
def seed():
    s = load_scenario("seed-fault")
    p = s.truth_parameters()
    return s, p, fc.trim(s.velocity, s.altitude, 0.0, p, throw=True)


# --- registry -------------------------------------------------------------------------------


def test_every_registered_design_builds_at_the_seed_trim(seed):
    _, _, tp = seed
    names = fc.designs.names()
    assert {"lqr", "lmi", "slc", "afts-smc", "afts-smc-trim"} <= set(names)
    for name in names:
        ctrl = fc.designs.create(name, tp)
        assert isinstance(ctrl, Controller) and ctrl.compiled, name
        assert ctrl.provenance["registry"]["name"] == name
        dz, out = ctrl.evaluate(
            0.0, ctrl.z0, tp.states, np.r_[tp.velocity, 0, 0, 0, tp.altitude, 0, 0, 0, 0]
        )
        assert np.all(np.isfinite(dz)) and np.all(np.isfinite(out)), name
        if name in ("lqr", "lmi"):
            # u = u_trim - K (x - x_trim): exactly the trim inputs at trim. (The inverting
            # designs invert the design model, which needs other inputs than the truth.)
            np.testing.assert_allclose(out[:2], tp.inputs, rtol=0, atol=1e-12, err_msg=name)


def test_unknown_names_and_options_are_refused_with_the_reason(seed):
    _, _, tp = seed
    with pytest.raises(InputError, match="did you mean 'lqr'"):
        fc.designs.create("lqrr", tp)
    with pytest.raises(InputError, match="takes no option 'gain'"):
        fc.designs.create("lqr", tp, gain=3.0)
    with pytest.raises(InputError, match="cannot import"):
        fc.designs.create("no_such_module_xyz:create", tp)
    with pytest.raises(InputError, match="has no"):
        fc.designs.create("fahvctl.designs.lqr:no_such_factory", tp)
    bad = dataclasses.replace(tp, success=False, message="no trim here")
    with pytest.raises(InputError, match="failed trim"):
        fc.designs.create("lqr", bad)


def test_a_spec_outside_the_package_is_accepted(seed, monkeypatch):
    _, _, tp = seed
    monkeypatch.syspath_prepend(str(PLUGINS))
    ctrl = fc.designs.create("user_pid:create", tp, kp_V=0.05)
    assert ctrl.name == "user-pid" and not ctrl.compiled
    assert ctrl.provenance["registry"]["source"] == "module:function spec"
    assert ctrl.provenance["registry"]["options"] == {"kp_V": 0.05}


# --- the contract ---------------------------------------------------------------------------


def test_named_constants_index_what_they_name():
    for i, name in enumerate(physics.STATE_NAMES):
        assert getattr(model_signals, "X_" + name.upper()) == i
    assert (model_signals.U_PHI_C, model_signals.U_DELTA_E) == (0, 1)
    from fahvctl.model._iolin_generated import OUTPUT_NAMES as CHAIN

    assert len(CHAIN) == model_signals.N_CHAIN
    for i, name in enumerate(CHAIN):
        assert getattr(model_signals, "C_" + name.upper()) == i
    for i, name in enumerate(sim_signals.REFERENCE_NAMES):
        assert getattr(sim_signals, "R_" + name.upper()) == i
    assert len(sim_signals.REFERENCE_NAMES) == sim_signals.N_REFERENCES
    for i, kind in enumerate(sim_signals.FAULT_KINDS):
        assert getattr(sim_signals, "FAULT_" + kind.upper()) == i
    assert sim_signals.COMMAND_NAMES[sim_signals.OUT_PHI_C_CMD] == "Phi_c_cmd"
    assert sim_signals.COMMAND_NAMES[sim_signals.OUT_DELTA_E_CMD] == "delta_e_cmd"
    codes = [
        v for k, v in vars(sim_signals).items() if k.startswith("STATUS_") and isinstance(v, int)
    ]
    assert set(codes) == set(sim_signals.STATUS_MESSAGES)


def test_a_function_without_a_file_compiles_in_memory():
    namespace = {}
    exec(  # a notebook cell: no source file, so no on-disk cache
        "def hold(t, x, y, r, p, dx, out):\n    out[0] = p[0]\n    out[1] = p[1]\n",
        namespace,
    )
    update = controller_function(namespace["hold"])
    ctrl = Controller(name="hold", update=update, params=[0.3, 0.1], z0=[], state_names=())
    assert ctrl.compiled
    np.testing.assert_array_equal(ctrl.evaluate(0.0, [], np.zeros(13), np.zeros(9))[1],
                                  [0.3, 0.1])  # fmt: skip


def test_a_numba_function_of_another_signature_is_refused():
    from numba import njit

    @njit
    def update(t, x, y, r, p, dx, out):
        out[0] = 0.0

    # compiled lazily (never for the contract's signature): it would be called from the
    # loop as a Python object, so it is refused with the way to do it
    with pytest.raises(TypeError, match="controller_function"):
        Controller(name="x", update=update, params=[], z0=[], state_names=())


# --- plain-Python controllers ---------------------------------------------------------------


def test_plain_python_controller_completes_the_seed_run_as_the_compiled_one(seed):
    """The LQR's law run uncompiled (its plain Python source) through the Python-level loop
    flies the whole 200 s seed run, fault included, and matches the compiled run exactly:
    both loops run the same compiled sample step."""
    s, p, tp = seed
    compiled = fc.designs.create("lqr", tp)
    plain = Controller(
        name="lqr-python",
        update=law._update_py,
        params=compiled.params,
        z0=compiled.z0,
        state_names=compiled.state_names,
        diagnostic_names=compiled.diagnostic_names,
    )
    assert not plain.compiled
    runs = [
        fc.simulate(
            p, c, s.reference(), x0=tp, t_final=s.t_final, actuator=s.actuator(p), record_every=100
        )  # fmt: skip
        for c in (compiled, plain)
    ]
    assert runs[0].success and runs[1].success, runs[1].message
    assert runs[1].provenance["controller_loop"] == "python"
    np.testing.assert_array_equal(runs[1].states, runs[0].states)
    np.testing.assert_array_equal(runs[1].inputs_applied, runs[0].inputs_applied)
    assert runs[1].extremes == runs[0].extremes


def test_extremes_use_every_sample(seed):
    s, p, tp = seed
    ctrl = fc.designs.create("lqr", tp)
    full, sparse = (
        fc.simulate(p, ctrl, s.reference(), x0=tp, t_final=20.0, record_every=k)
        for k in (1, 100000000)
    )
    assert sparse.time.size == 2  # first and last sample only
    e_v = np.abs(full["V"] - full["V_d"]).max()
    assert full.extremes["max_abs_e_V"] == pytest.approx(e_v, rel=0, abs=0)
    assert sparse.extremes == full.extremes
    assert np.abs(sparse["V"] - sparse["V_d"]).max() < 0.5 * e_v  # the record alone misses it


# --- through the command line ---------------------------------------------------------------


def _cli(*args, tmp_path):
    env = {**os.environ, "PYTHONPATH": str(PLUGINS)}
    return subprocess.run(
        [sys.executable, "-m", "fahvctl.cli", *args],
        capture_output=True, text=True, timeout=300, cwd=tmp_path, env=env,
    )  # fmt: skip


def test_user_controller_runs_in_simulate_and_compare(tmp_path):
    sim = _cli("simulate", "--controller", "user_pid:create", "--t-final", "2", "--json",
               tmp_path=tmp_path)  # fmt: skip
    assert sim.returncode == 0, sim.stderr
    assert '"success": true' in sim.stdout
    cmp_ = _cli("compare", "--controllers", "user_pid:create_compiled,lqr", "--scenarios",
                "nominal", "--t-final", "2", "--out", str(tmp_path / "cmp"),
                tmp_path=tmp_path)  # fmt: skip
    assert cmp_.returncode == 0, cmp_.stderr
    report = (tmp_path / "cmp" / "report.html").read_text()
    assert "user_pid:create_compiled" in report


def test_designs_command_lists_the_registry(tmp_path):
    out = _cli("designs", tmp_path=tmp_path)
    assert out.returncode == 0, out.stderr
    for name in registry.BUILTIN:
        assert name in out.stdout


def test_simulate_refuses_a_horizon_shorter_than_one_sample(seed):
    s, p, tp = seed
    ctrl = fc.designs.create("lqr", tp)
    for t_final in (0.0, 0.0004, -5.0):
        with pytest.raises(ValueError, match="at least one sample"):
            fc.simulate(p, ctrl, s.reference(), x0=tp, t_final=t_final)
    assert fc.simulate(p, ctrl, s.reference(), x0=tp, t_final=0.001).final_time == 0.001


def test_an_installed_entry_point_joins_the_registry(seed, tmp_path, monkeypatch):
    """A package that declares ``[project.entry-points."fahvctl.designs"]`` appears by name
    (the distribution's metadata is written by hand here, as pip would install it)."""
    _, _, tp = seed
    dist = tmp_path / "my_pid_pkg-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-pid-pkg\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[fahvctl.designs]\nmy-pid = user_pid:create\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.syspath_prepend(str(PLUGINS))
    assert "my-pid" in fc.designs.names()
    entry = fc.designs.resolve("my-pid")
    assert entry.source == "entry point (my-pid-pkg)"
    ctrl = fc.designs.create("my-pid", tp)
    assert ctrl.name == "user-pid" and ctrl.provenance["registry"]["name"] == "my-pid"
