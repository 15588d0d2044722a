"""The python-control wrapper runs the compiled physics; the design model is a set of flags."""

import numpy as np
import pytest

from fahvctl import plant_system, trim
from fahvctl.model import physics


def _state(tp, **changes):
    x = tp.states.copy()
    for name, value in changes.items():
        x[physics.STATE_NAMES.index(name)] = value
    return x


def test_named_signals(flexible):
    sys = plant_system(flexible)
    assert tuple(sys.state_labels) == physics.STATE_NAMES
    assert tuple(sys.input_labels) == ("Phi_c", "delta_e")
    for name in ("V", "h", "gamma", "alpha", "Q", "dynamic_pressure", "lift", "drag", "thrust"):
        assert name in sys.output_labels


def test_wrapper_equals_physics(flexible):
    tp = trim(7846.4, 85000.0, 0.0, flexible)
    sys = plant_system(flexible)
    x = _state(tp, Q=0.01, eta1=0.4)
    u = np.array([0.5, 0.1])
    # Oracle: the same compiled function called directly; identical bits expected.
    np.testing.assert_array_equal(sys.dynamics(0.0, x, u), physics.rhs(x, u, flexible.vector))
    np.testing.assert_array_equal(sys.output(0.0, x, u), physics.outputs(x, u, flexible.vector))


def test_outputs_finite_at_zero_input(flexible):
    # python-control feeds zero inputs to outputs in interconnections (docs/python-control.md s4).
    sys = plant_system(flexible)
    tp = trim(7846.4, 85000.0, 0.0, flexible)
    assert np.all(np.isfinite(sys.output(0.0, tp.states, np.zeros(2))))
    assert np.all(np.isfinite(sys.output(0.0, np.zeros(13), np.zeros(2))))


def test_design_model_flags(flexible):
    tp = trim(7846.4, 85000.0, 0.0, flexible)
    full = plant_system(flexible)
    design = plant_system(flexible, design=True)
    x = _state(tp, eta1=0.5, eta2=0.2, eta3=0.1)
    il, idr = physics.OUTPUT_NAMES.index("lift"), physics.OUTPUT_NAMES.index("drag")
    # Design model: lift and drag do not depend on delta_e (exactly), nor on eta.
    y1 = design.output(0.0, x, np.array([0.3, 0.0]))
    y2 = design.output(0.0, x, np.array([0.3, 0.2]))
    y3 = design.output(0.0, _state(tp), np.array([0.3, 0.2]))
    assert y1[il] == y2[il] and y1[idr] == y2[idr]
    assert y2[il] == y3[il] and y2[idr] == y3[idr]
    # The full model does depend on them (drag through delta_e^2, lift through eta).
    f1 = full.output(0.0, x, np.array([0.3, 0.0]))
    f2 = full.output(0.0, x, np.array([0.3, 0.2]))
    assert f1[idr] != f2[idr]
    f3 = full.output(0.0, _state(tp), np.array([0.3, 0.2]))
    assert f2[il] != f3[il]


def test_rigid_elastic_modes_undriven(rigid):
    # No coupling section: the modes neither move nor affect the rigid body.
    tp = trim(7846.4, 85000.0, 0.0, rigid)
    d = physics.rhs(tp.states, tp.inputs, rigid.vector)
    assert np.all(d[5:11] == 0.0)


@pytest.mark.parametrize("name", ["parker2007-rigid", "flexible"])
def test_engine_second_order(name, rigid, flexible):
    p = rigid if name == "parker2007-rigid" else flexible
    x = np.zeros(13)
    x[0], x[2], x[11], x[12] = 7800.0, 85000.0, 0.2, 0.1
    d = physics.rhs(x, np.array([0.5, 0.0]), p.vector)
    wn, zn = p["omega_n"], p["zeta_n"]
    # Oracle: Phi'' = -2 zeta wn Phi' - wn^2 (Phi - Phi_c), by hand.
    assert d[12] == pytest.approx(-2 * zn * wn * 0.1 - wn**2 * (0.2 - 0.5), rel=1e-14)
