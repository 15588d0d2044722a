"""The bias of the paper's derivative chain and the steady tracking offsets it sets
(docs/smc-analysis.md s3).

The law computes ``(V', V'', h', h'', h''')`` from the design model at the measured state. At a
trim of the truth the true derivatives are zero, so the chain's value there *is* its bias. At
a steady state the integral surfaces settle where ``G_V = 0`` and ``G_h = 0`` hold for the
biased derivatives:

    l1V sig^a1V(e_V) + l2V sig^a2V(b_V') + l3V sig^a3V(b_V'') = 0,
    l1h sig^a1h(e_h) + l2h sig^a2h(b_h') + l3h sig^a3h(b_h'') + l4h sig^a4h(b_h''') = 0,

which gives the steady offsets ``e_V`` and ``e_h`` in closed form.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["chain_biases", "steady_offsets"]


def _sig(x: float, a: float) -> float:
    return math.copysign(abs(x) ** a, x) if x != 0.0 else 0.0


def chain_biases(truth, trim_point, chain_offset=None) -> tuple[float, ...]:
    """The law's chain at a trim of ``truth`` (where the true derivatives are zero).

    Parameters
    ----------
    truth : VehicleParameters
        The simulated plant.
    trim_point : TrimPoint
        A trim of ``truth``.
    chain_offset : array_like, shape (5,), optional
        Offsets the law subtracts (the calibrated variant).

    Returns
    -------
    tuple of float
        ``(V', V'', h', h'', h''')`` biases [ft/s^2, ft/s^3, ft/s, ft/s^2, ft/s^3].

    Examples
    --------
    >>> from fahvctl import load_parameters, trim
    >>> p = load_parameters("flexible").design_model()
    >>> max(abs(b) for b in chain_biases(p, trim(7710.0, 85000.0, 0.0, p))) < 1e-9
    True
    """
    from fahvctl.model.iolin import io_chain

    chain, _, _ = io_chain(trim_point.states, truth.design_model().vector)
    if chain_offset is not None:
        chain = chain - np.asarray(chain_offset, dtype=float)
    return tuple(float(c) for c in chain)


def steady_offsets(design, biases) -> tuple[float, float]:
    """The steady ``(e_V, e_h)`` [ft/s, ft] where G_V = G_h = 0 with the chain ``biases``.

    Examples
    --------
    >>> from fahvctl.designs.smc_design import load_design
    >>> steady_offsets(load_design("wang2013"), (0.0, 0.0, 0.0, 0.0, 0.0))
    (0.0, 0.0)
    """
    bv1, bv2, bh1, bh2, bh3 = (float(b) for b in biases)
    l1v, l2v, l3v = design.gains_V
    a1v, a2v, a3v = (float(a) for a in design.exponents_V)
    l1h, l2h, l3h, l4h = design.gains_h
    a1h, a2h, a3h, a4h = (float(a) for a in design.exponents_h)
    rest_v = l2v * _sig(bv1, a2v) + l3v * _sig(bv2, a3v)
    rest_h = l2h * _sig(bh1, a2h) + l3h * _sig(bh2, a3h) + l4h * _sig(bh3, a4h)
    return (_sig(-rest_v / l1v, 1.0 / a1v), _sig(-rest_h / l1h, 1.0 / a1h))
