"""Metrics: pure functions checked on signals whose values are known by hand."""

import math

import numpy as np
import pytest

from fahvctl.sim import metrics


def test_integral_errors_by_hand():
    t = np.linspace(0.0, 2.0, 2001)
    e = np.where(t < 1.0, 1.0, -2.0)
    m = metrics.integral_errors(t, e)
    # Oracle: IAE = 1 + 2, ISE = 1 + 4, ITAE = int_0^1 t dt + 2 int_1^2 t dt = 0.5 + 3;
    # the trapezoid rule blurs the jump over one step of 1e-3 s.
    assert m["IAE"] == pytest.approx(3.0, abs=2e-3)
    assert m["ISE"] == pytest.approx(5.0, abs=5e-3)
    assert m["ITAE"] == pytest.approx(3.5, abs=3e-3)


def test_settling_overshoot_and_recovery():
    t = np.linspace(0.0, 10.0, 10001)
    y = 1.0 - np.exp(-t) * np.cos(3.0 * t)  # step response with overshoot
    ts = metrics.settling_time(t, y, 1.0, 0.02)
    # Oracle: the envelope exp(-t) enters the 2 % band after t = ln(50) = 3.9 s at the latest.
    assert 0.0 < ts <= math.log(50.0) + 1e-3
    assert np.all(np.abs(y[t >= ts] - 1.0) <= 0.02)
    peak = 100.0 * (y.max() - 1.0)
    assert metrics.overshoot_percent(y, 0.0, 1.0) == pytest.approx(peak, rel=1e-12)
    e = np.where((t > 5.0) & (t < 6.5), 0.5, 0.0)
    assert metrics.recovery_time(t, e, 5.0, 0.1) == pytest.approx(1.5, abs=2e-3)
    assert math.isnan(metrics.settling_time(t, t, 1.0, 0.01))  # never settles


def test_chattering_and_energy():
    t = np.linspace(0.0, 1.0, 1001)
    u = np.where(np.arange(t.size) % 2 == 0, 1.0, -1.0)  # +-1 every step
    # Oracle: 1000 jumps of 2 over 1 s.
    assert metrics.total_variation_rate(t, u) == pytest.approx(2000.0, rel=1e-12)
    ramp = t.copy()
    assert metrics.control_energy(t, ramp) == pytest.approx(1.0 / 3.0, rel=1e-6)
