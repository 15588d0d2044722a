"""Describing-function prediction of the seed law's e_h' limit cycle (docs/smc-analysis.md s3).

The paper's law computes h', h'' and h''' from the design model. ``h' = V sin(gamma)`` is exact,
but h'' and h''' carry biases ``b2``, ``b3`` wherever truth and design model differ (the
elevator and canard drag and the elastic forces of the full model). On the sliding surface
``s_h = const`` the law imposes

    e_h'''' = -(l1h sig^a1h(e_h) + l2h sig^a2h(e_h') + l3h sig^a3h(e_h'' + b2)
                + l4h sig^a4h(e_h''' + b3)).

At the steady state ``e_h' = e_h'' = e_h''' = 0`` and ``e_h`` settles at the offset ``e_h0``
where the constant terms cancel. About that point the biased terms are finite gains::

    g1 = l1h a1h |e_h0|^(a1h - 1),  g3 = l3h a3h |b2|^(a3h - 1),  g4 = l4h a4h |b3|^(a4h - 1),

while ``l2h sig^a2h(e_h')`` (a2h = 1/2) sits at its infinite-gain point. With ``x = e_h'`` the
loop is ``x = -G(s) N(x)``, ``G(s) = s / (s^4 + g4 s^3 + g3 s^2 + g1)``, and the describing
function of ``N(x) = l2h sig^a(x)`` for ``x = A sin(omega t)`` is
``N(A) = l2h c(a) A^(a - 1)``, ``c(a) = (2/sqrt(pi)) Gamma(a/2 + 1) / Gamma(a/2 + 3/2)``.
Harmonic balance ``1 + N(A) G(j omega) = 0`` needs ``Im G = 0``: ``omega^4 - g3 omega^2 + g1 = 0``,
and there ``Re G = -1/(g4 omega^2)``, so ``N(A) = g4 omega^2``. The linear loop with gain K on x
(``s^4 + g4 s^3 + g3 s^2 + K s + g1``) is stable by Routh only for K between the two crossings'
``g4 omega^2``; N(A) falls as A grows, so small oscillations grow until N(A) = g4 omega_high^2:
the **higher** crossing is the stable cycle.

The elevator's part: the velocity chain has no infinite-gain point, so Phi_c takes no part in
the cycle to first order, and the elevator's fundamental is ``A / |P(j omega)|`` with P the
full model's linearized transfer function from delta_e to h' at the final trim. Both
amplitudes are of the **fundamental**; the elevator's full peak-to-peak is larger, because the
sig^(1/2) waveform reaches the elevator directly (its odd harmonics).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

__all__ = [
    "describing_coefficient",
    "LimitCyclePrediction",
    "predict_limit_cycle",
    "MeasuredCycle",
    "measure_cycle",
]


def describing_coefficient(a: float) -> float:
    """``c(a)`` in the describing function ``N(A) = c(a) A^(a-1)`` of ``sig^a(x)``.

    Examples
    --------
    >>> describing_coefficient(1.0)  # a linear gain is its own describing function
    1.0
    >>> round(describing_coefficient(0.5), 4)
    1.1128
    """
    return float(2.0 / math.sqrt(math.pi) * math.gamma(a / 2 + 1) / math.gamma(a / 2 + 1.5))


def _sig(x: float, a: float) -> float:
    return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0


@dataclasses.dataclass(frozen=True, kw_only=True)
class LimitCyclePrediction:
    """The predicted e_h' limit cycle (fundamentals).

    Attributes
    ----------
    success : bool
        False when no cycle is predicted (``message`` says why).
    message : str
    frequency_hz : float
        Cycle frequency [Hz] (nan without a cycle).
    amplitude_h_dot : float
        Amplitude of e_h''s fundamental [ft/s].
    amplitude_delta_e : float
        Amplitude of the elevator's fundamental [rad].
    biases : tuple of float
        ``(V', V'', h', h'', h''')`` of the design chain at the final trim, where the truth's
        are zero [ft/s^2, ft/s^3, ft/s, ft/s^2, ft/s^3].
    e_h0 : float
        Predicted altitude offset [ft].
    gains : tuple of float
        ``(g1, g3, g4)`` [1/s^4, 1/s^2, 1/s].
    unstable_frequency_hz, unstable_amplitude_h_dot : float
        The other crossing (an unstable cycle) [Hz, ft/s].
    """

    success: bool
    message: str
    frequency_hz: float = math.nan
    amplitude_h_dot: float = math.nan
    amplitude_delta_e: float = math.nan
    biases: tuple = ()
    e_h0: float = math.nan
    gains: tuple = ()
    unstable_frequency_hz: float = math.nan
    unstable_amplitude_h_dot: float = math.nan

    @property
    def peak_to_peak_delta_e_deg(self) -> float:
        """Peak-to-peak of the elevator's fundamental [deg]."""
        return math.degrees(2.0 * self.amplitude_delta_e)

    def as_dict(self) -> dict:
        """JSON-ready."""
        d = dataclasses.asdict(self)
        d["biases"], d["gains"] = list(self.biases), list(self.gains)
        d["peak_to_peak_delta_e_deg"] = self.peak_to_peak_delta_e_deg
        return d


def predict_limit_cycle(design, truth, final_trim, *, chain_offset=None, bias_floor=1e-9):
    """Predict the e_h' limit cycle of the paper's law.

    Parameters
    ----------
    design : Design
        The SMC design (Table 1 gains and exponents).
    truth : VehicleParameters
        The simulated plant (its design model is the controller's).
    final_trim : TrimPoint
        Trim of ``truth`` at the commanded final condition (V + dV, h + dh).
    chain_offset : array_like, shape (5,), optional
        Offsets the law subtracts from its chain (the calibrated variant's value of the chain
        at the initial trim; :func:`fahvctl.designs.smc.law_parameters`); default none.
    bias_floor : float, optional
        ``|b2|`` or ``|b3|`` below this means no bias (matched truth): no finite gains and no
        cycle predicted.

    Returns
    -------
    LimitCyclePrediction
    """
    from fahvctl.model.iolin import io_chain
    from fahvctl.model.linearize import jacobians
    from fahvctl.model.signals import X_GAMMA

    if not final_trim.success:
        return LimitCyclePrediction(success=False, message=f"trim failed: {final_trim.message}")
    chain, _, _ = io_chain(final_trim.states, truth.design_model().vector)
    if chain_offset is not None:
        chain = chain - np.asarray(chain_offset, dtype=float)
    biases = tuple(float(c) for c in chain)
    b1, b2, b3 = biases[2], biases[3], biases[4]
    base = {"biases": biases}
    if abs(b1) > bias_floor:
        return LimitCyclePrediction(
            success=False, message=f"h' is biased ({b1:.3g} ft/s): not this mechanism", **base
        )
    if abs(b2) <= bias_floor or abs(b3) <= bias_floor:
        return LimitCyclePrediction(
            success=False,
            message="no bias in h'' or h''' (matched model): no finite gains, no cycle",
            **base,
        )
    a1, a2, a3, a4 = (float(a) for a in design.exponents_h)
    l1, l2, l3, l4 = design.gains_h
    c0 = -(l3 * _sig(b2, a3) + l4 * _sig(b3, a4))
    e_h0 = _sig(c0 / l1, 1.0 / a1)
    g1 = l1 * a1 * abs(e_h0) ** (a1 - 1.0)
    g3 = l3 * a3 * abs(b2) ** (a3 - 1.0)
    g4 = l4 * a4 * abs(b3) ** (a4 - 1.0)
    base.update(e_h0=e_h0, gains=(g1, g3, g4))
    disc = g3 * g3 - 4.0 * g1
    if disc <= 0.0 or not 0.0 < a2 < 1.0:
        return LimitCyclePrediction(
            success=False, message="G(j omega) never crosses the negative real axis", **base
        )
    coef = l2 * describing_coefficient(a2)
    found = []
    for w2 in ((g3 + math.sqrt(disc)) / 2.0, (g3 - math.sqrt(disc)) / 2.0):
        omega = math.sqrt(w2)
        amp = (g4 * w2 / coef) ** (1.0 / (a2 - 1.0))  # N(A) = g4 omega^2
        found.append((omega, amp))
    (omega, amp), (omega_u, amp_u) = found
    A, Bu, _, _ = jacobians(final_trim.states, final_trim.inputs, truth)
    n = A.shape[0]
    c_hdot = np.zeros(n)
    c_hdot[X_GAMMA] = final_trim.velocity * math.cos(final_trim.gamma)
    response = np.linalg.solve(1j * omega * np.eye(n) - A, Bu[:, 1])
    gain_de = abs(c_hdot @ response)  # |h'/delta_e| at omega [ft/s per rad]
    return LimitCyclePrediction(
        success=True,
        message=f"stable cycle at {omega / (2 * math.pi):.3g} Hz",
        frequency_hz=omega / (2 * math.pi),
        amplitude_h_dot=amp,
        amplitude_delta_e=float(amp / gain_de),
        unstable_frequency_hz=omega_u / (2 * math.pi),
        unstable_amplitude_h_dot=amp_u,
        **base,
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class MeasuredCycle:
    """A cycle measured on a recorded signal.

    Attributes
    ----------
    frequency_hz : float
        From the mean period between upward zero crossings of the detrended signal [Hz].
    amplitude : float
        Amplitude of the fundamental (least squares at that frequency) [signal units].
    peak_to_peak : float
        Full peak-to-peak of the detrended signal, harmonics included [signal units].
    cycles : int
        Whole periods in the window.
    """

    frequency_hz: float
    amplitude: float
    peak_to_peak: float
    cycles: int

    def as_dict(self) -> dict:
        """JSON-ready."""
        return dataclasses.asdict(self)


def measure_cycle(time, signal) -> MeasuredCycle:
    """Frequency and amplitude of the oscillation in ``signal`` over ``time``.

    A quadratic trend is removed first (what remains of the manoeuvre).

    Examples
    --------
    >>> t = np.linspace(0.0, 50.0, 50001)
    >>> m = measure_cycle(t, 3.0 + 0.1 * t + 2.0 * np.sin(2 * np.pi * 0.5 * t))
    >>> round(m.frequency_hz, 2), round(m.amplitude, 2)
    (0.5, 2.0)
    """
    t = np.asarray(time, dtype=float)
    x = np.asarray(signal, dtype=float)
    x = x - np.polyval(np.polyfit(t - t[0], x, 2), t - t[0])
    up = np.flatnonzero((x[:-1] < 0.0) & (x[1:] >= 0.0))
    if up.size < 3:
        return MeasuredCycle(frequency_hz=math.nan, amplitude=0.0, peak_to_peak=0.0, cycles=0)
    # Linear interpolation of each crossing time.
    tc = t[up] - x[up] * (t[up + 1] - t[up]) / (x[up + 1] - x[up])
    freq = (tc.size - 1) / (tc[-1] - tc[0])
    basis = np.column_stack([np.cos(2 * np.pi * freq * t), np.sin(2 * np.pi * freq * t)])
    coef = np.linalg.lstsq(basis, x, rcond=None)[0]
    return MeasuredCycle(
        frequency_hz=float(freq),
        amplitude=float(np.hypot(*coef)),
        peak_to_peak=float(x.max() - x.min()),
        cycles=int(tc.size - 1),
    )
