"""Trim: residual, envelope coverage, infeasible conditions, climbing trims."""

import math

import numpy as np
import pytest

from fahvctl import trim, trim_map
from fahvctl.model import physics
from fahvctl.model.trim import SPEED_OF_SOUND_85KFT, TrimError

MACHS = (7.0, 8.0, 9.0)
ALTITUDES = (80000.0, 85000.0, 90000.0)


@pytest.mark.parametrize("name", ["parker2007-rigid", "flexible"])
@pytest.mark.parametrize("mach", MACHS)
@pytest.mark.parametrize("altitude", ALTITUDES)
def test_envelope_converges_from_default_guess(name, mach, altitude, rigid, flexible):
    p = rigid if name == "parker2007-rigid" else flexible
    tp = trim(mach * SPEED_OF_SOUND_85KFT, altitude, 0.0, p)
    assert tp.success, tp.message
    # Oracle: an equilibrium has zero state derivative (except h' = V sin gamma = 0 here).
    d = physics.rhs(tp.states, tp.inputs, p.vector)
    assert np.max(np.abs(d[[0, 1, 3, 4]])) < 1e-9
    assert np.max(np.abs(d[5:])) < 1e-7  # modal accelerations in 1/s^2 (omega^2 ~ 1e4)
    assert all(tp.within_limits.values())


def test_quoted_trim_is_a_sanity_band_only(rigid):
    # docs/model.md s3.5: the often quoted trim (alpha 1.5153 deg, delta_e 11.4635 deg,
    # Phi 0.2514 at 7702.0808 ft/s) is not an exact equilibrium; within about 10 %.
    tp = trim(7702.0808, 85000.0, 0.0, rigid)
    assert math.degrees(tp.alpha) == pytest.approx(1.5153, rel=0.10)
    assert math.degrees(tp.delta_e) == pytest.approx(11.4635, rel=0.10)
    assert tp.Phi == pytest.approx(0.2514, rel=0.10)


@pytest.mark.parametrize("name", ["parker2007-rigid", "flexible"])
def test_climbing_trim(name, rigid, flexible):
    p = rigid if name == "parker2007-rigid" else flexible
    gamma = math.radians(3.0)
    tp = trim(7846.4, 85000.0, gamma, p)
    assert tp.success, tp.message
    d = physics.rhs(tp.states, tp.inputs, p.vector)
    # Oracle: steady climb means V' = gamma' = Q' = 0 and h' = V sin gamma.
    assert np.max(np.abs(d[[0, 1, 4]])) < 1e-9
    assert d[2] == pytest.approx(7846.4 * math.sin(gamma), rel=1e-12)
    level = trim(7846.4, 85000.0, 0.0, p)
    assert tp.Phi > level.Phi  # climbing needs more thrust


@pytest.mark.parametrize("name", ["parker2007-rigid", "flexible"])
def test_infeasible_condition_fails_clearly(name, rigid, flexible):
    p = rigid if name == "parker2007-rigid" else flexible
    tp = trim(2000.0, 85000.0, 0.0, p)
    assert not tp.success
    assert "no trim" in tp.message and "2000.0 ft/s" in tp.message
    assert tp.residual_norm > 1e-3
    with pytest.raises(TrimError, match="no trim"):
        trim(2000.0, 85000.0, 0.0, p, throw=True)


def test_bad_arguments():
    with pytest.raises(ValueError, match="velocity"):
        trim(-1.0, 85000.0)
    with pytest.raises(ValueError, match="finite"):
        trim(float("nan"), 85000.0)


def test_limits_reported(rigid):
    narrow = rigid.with_values(delta_e_max=math.radians(5.0))
    tp = trim(7846.4, 85000.0, 0.0, narrow)
    assert tp.success and not tp.within_limits["delta_e"]
    assert "outside configured limits: delta_e" in tp.message


def test_coupling_zeroed_reproduces_rigid(rigid, flexible):
    # The flexible set with canard and coupling removed is the rigid model.
    stripped = flexible.with_coupling_zeroed().with_values(
        CL_dc=0.0, CD_dc2=0.0, CD_dc=0.0, CM_dc=0.0, k_ec=0.0
    )
    a = trim(7846.4, 85000.0, 0.0, stripped)
    b = trim(7846.4, 85000.0, 0.0, rigid)
    # Oracle: the same equations and numbers; agreement to solver tolerance.
    np.testing.assert_allclose(a.states, b.states, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(a.inputs, b.inputs, rtol=1e-9)


def test_trim_map(rigid, mplcleanup):
    from fahvctl.model.plots import plot_trim_map

    vs = np.array([7.0, 8.0, 9.0]) * SPEED_OF_SOUND_85KFT
    hs = np.array([80000.0, 90000.0])
    tm = trim_map(vs, hs, 0.0, rigid)
    assert tm.success.all()
    single = trim(vs[1], hs[1], 0.0, rigid)
    assert tm.alpha[1, 1] == pytest.approx(single.alpha, rel=1e-9)
    fig = plot_trim_map(tm)
    assert len(fig.axes) >= 3
