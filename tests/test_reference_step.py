"""The reference's compiled RK4 step (fahvctl.sim.references.reference_step)."""

import numpy as np
import pytest

from fahvctl.sim.references import (
    Reference,
    prefilter_reference,
    reference_function,
    reference_step,
    smooth_prefilter_reference,
)


def _rk4_in_python(ref, t, h, w):
    """Oracle: classical RK4 written out in Python, calling the compiled deriv four times
    (Python floats are IEEE doubles: the same operations in the same order give the same
    bits as the compiled step)."""
    p = np.array(ref.params)

    def f(tt, ww):
        dw = np.empty(ww.size)
        ref.deriv(float(tt), ww, p, dw)
        return dw

    q1 = f(t, w)
    q2 = f(t + 0.5 * h, np.array([w[i] + 0.5 * h * q1[i] for i in range(w.size)]))
    q3 = f(t + 0.5 * h, np.array([w[i] + 0.5 * h * q2[i] for i in range(w.size)]))
    q4 = f(t + h, np.array([w[i] + h * q3[i] for i in range(w.size)]))
    return np.array(
        [w[i] + h / 6.0 * (q1[i] + 2.0 * q2[i] + 2.0 * q3[i] + q4[i]) for i in range(w.size)]
    )


@pytest.mark.parametrize(
    "ref",
    [
        prefilter_reference(7846.4, 85000.0, delta_velocity=100.0, delta_altitude=1000.0),
        smooth_prefilter_reference(7710.0, 85000.0, delta_velocity=100.0, step_time=0.01),
    ],
    ids=["prefilter2", "prefilter5"],
)
def test_step_is_the_rk4_formula_bit_for_bit(ref):
    # oracle: RK4 written out in Python on the same deriv; bitwise, because the step must
    # keep the engine's results bit for bit (the step time crosses the step command)
    w = np.array(ref.w0)
    p = np.array(ref.params)
    work = np.empty((5, w.size))
    h = 1e-3
    for k in range(30):
        t = k * h
        expected = _rk4_in_python(ref, t, h, w.copy())
        ref.step(t, h, w, p, work)
        np.testing.assert_array_equal(w, expected)
    assert np.any(w != np.array(ref.w0))  # it moved


def test_a_step_of_another_size_is_loud():
    # a w or work that is not the generator's size must not be read or written past its end:
    # the step writes NaN, which the engine reports as a non-finite reference
    ref = prefilter_reference(7846.4, 85000.0, delta_velocity=100.0)
    wrong = reference_step(ref.deriv, 7)
    p = np.array(ref.params)
    w = np.array(ref.w0)
    wrong(0.0, 1e-3, w, p, np.empty((5, 7)))
    assert np.all(np.isnan(w))
    w = np.array(ref.w0)
    ref.step(0.0, 1e-3, w, p, np.empty((4, 4)))  # work one row short
    assert np.all(np.isnan(w))


def _decay_deriv_py(t, w, p, dw):
    dw[0] = -p[0] * w[0]


def _decay_output_py(t, w, p, r):
    for i in range(9):
        r[i] = 0.0
    r[0] = w[0]


def test_a_new_generator_gets_its_step_from_deriv():
    # oracle: the exact solution of w' = -a w; RK4's global error here is 3.7e-10
    # (about T a e^-aT (h a)^4 / 120), so 1e-9 fails if the step is not fourth order
    ref = Reference(
        name="decay",
        deriv=reference_function(_decay_deriv_py),
        output=reference_function(_decay_output_py),
        params=[2.0],
        w0=[1.0],
        state_names=("w",),
    )
    assert ref.step is ref.step  # generated once
    w = np.array(ref.w0)
    work = np.empty((5, 1))
    for k in range(100):
        ref.step(k * 0.01, 0.01, w, np.array(ref.params), work)
    assert abs(w[0] - np.exp(-2.0)) < 1e-9


def test_plain_python_deriv_is_refused():
    with pytest.raises(TypeError, match="reference_function"):
        reference_step(_decay_deriv_py, 1)
