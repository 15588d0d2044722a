"""The describing-function prediction of the e_h' limit cycle against the simulated cycle
(docs/smc-analysis.md s3). The simulated cycle is measured from each run, never written here."""

import math

import numpy as np
import pytest

from fahvctl.analysis.limit_cycle import describing_coefficient, measure_cycle, predict_limit_cycle
from fahvctl.model.iolin import io_chain
from fahvctl.model.trim import trim
from fahvctl.studies import seed as study

WINDOW = 50.0
"""Last seconds of the 200 s run over which the cycle is measured (after the fault)."""


def _prediction_and_measurement(cr):
    case, res = cr.case, cr.result
    final = trim(
        cr.trim_point.velocity + case.delta_velocity,
        cr.trim_point.altitude + case.delta_altitude,
        0.0,
        cr.params,
    )
    offset = None
    if case.chain_offset == "trim":
        offset = io_chain(cr.trim_point.states, cr.params.design_model().vector)[0]
    pred = predict_limit_cycle(cr.design, cr.params, final, chain_offset=offset)
    t = np.asarray(res.time)
    w = t >= t[-1] - WINDOW
    h_dot = np.asarray(res["V"]) * np.sin(np.asarray(res["gamma"]))
    e_h_dot = measure_cycle(t[w], (h_dot - np.asarray(res["h_d_dot"]))[w])
    elevator = measure_cycle(t[w], np.asarray(res["delta_e"])[w])
    return pred, e_h_dot, elevator


@pytest.mark.parametrize("chain_offset", ["none", "trim"])
def test_prediction_matches_the_simulated_cycle(chain_offset):
    cr = study.run_case(study.seed_case("lc", chain_offset=chain_offset))
    assert cr.result.success
    pred, e_h_dot, elevator = _prediction_and_measurement(cr)
    assert pred.success, pred.message
    assert e_h_dot.cycles >= 20  # enough periods in the window for a mean period
    # Oracle: the run itself; 10 % is the bound for a first-harmonic analysis.
    assert pred.frequency_hz == pytest.approx(e_h_dot.frequency_hz, rel=0.10)
    assert pred.frequency_hz == pytest.approx(elevator.frequency_hz, rel=0.10)
    assert pred.amplitude_h_dot == pytest.approx(e_h_dot.amplitude, rel=0.10)
    assert pred.amplitude_delta_e == pytest.approx(elevator.amplitude, rel=0.10)


def test_matched_truth_has_no_cycle():
    cr = study.run_case(study.seed_case("m", truth="design-model"))
    pred, _, elevator = _prediction_and_measurement(cr)
    assert not pred.success and "matched" in pred.message
    # Measured: the elevator's oscillation is at rounding level (1e-10 rad measured).
    assert elevator.amplitude < 1e-6


def test_describing_coefficient_against_quadrature():
    # Oracle: the first Fourier coefficient of sig^a(sin theta), integrated numerically.
    theta = np.linspace(0.0, 2 * math.pi, 200001)
    for a in (0.3, 0.5, 0.75, 1.0):
        y = np.sign(np.sin(theta)) * np.abs(np.sin(theta)) ** a * np.sin(theta)
        b1 = np.trapezoid(y, theta) / math.pi
        assert describing_coefficient(a) == pytest.approx(b1, rel=1e-6)


def test_measure_cycle_on_a_known_signal():
    t = np.arange(0.0, 50.0, 1e-3)
    x = 1.0 + 0.02 * t + 0.3 * np.sin(2 * math.pi * 0.8 * t) + 0.1 * np.sin(2 * math.pi * 2.4 * t)
    m = measure_cycle(t, x)
    # Oracle: the synthesis parameters (the third harmonic leaves the fundamental's fit alone).
    assert m.frequency_hz == pytest.approx(0.8, rel=1e-3)
    assert m.amplitude == pytest.approx(0.3, rel=1e-3)
