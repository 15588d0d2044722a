"""Input-output linearization of the FAHV design model (the seed's eqs. 2, 3 and 8).

On the design model (no elastic terms in the forces, no elevator or canard in lift and drag;
docs/model.md s4), with the second-order engine model,

- ``V''' = f_V + b11 Phi_c + b12 delta_e``,
- ``h'''' = f_h + b21 Phi_c + b22 delta_e``,

and V', V'' and h', h'', h''' are functions of the state alone. The expressions are derived
symbolically from :mod:`fahvctl.model.physics` by :mod:`fahvctl.model.codegen` and compiled
from the
committed module ``fahvctl.model._iolin_generated``; nothing here restates the physics and the
runtime never imports sympy.

Every function takes the full 13-state plant vector (only V, gamma, h, alpha, Q, Phi,
Phi_dot are read) and any parameter vector: the design-model flags are built into the
generated code, so passing ``params.vector`` of the full model gives the same result as
``params.design_model().vector``.

Units: V [ft/s], V' [ft/s^2], V'' [ft/s^3], f_V [ft/s^3]; h [ft], h' [ft/s] .. h''' [ft/s^3],
f_h [ft/s^4]; b11 [ft/s^3], b12 [ft/s^3/rad], b21 [ft/s^4], b22 [ft/s^4/rad].
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numba import njit

from fahvctl.model._iolin_generated import OUTPUT_NAMES, io_chain_into
from fahvctl.model.parameters import VehicleParameters, resolve_parameters
from fahvctl.model.signals import (
    C_B11,
    C_B12,
    C_B21,
    C_B22,
    C_F_H,
    C_F_V,
    C_H_DDDOT,
    C_V_DOT,
    N_CHAIN,
    X_ALPHA,
    X_GAMMA,
    X_H,
    X_PHI,
    X_PHI_DOT,
    X_Q,
    X_V,
)

__all__ = [
    "OUTPUT_NAMES",
    "CHAIN_NAMES",
    "IOChain",
    "InputMatrixMap",
    "io_chain_into",
    "io_chain",
    "evaluate",
    "input_matrix_map",
]

CHAIN_NAMES = ("V_dot", "V_ddot", "h_dot", "h_ddot", "h_dddot")
"""Names of the derivative chain returned by :func:`io_chain`, in order."""

_JIT = {"cache": True, "error_model": "numpy"}


@njit(**_JIT)
def io_chain(x, p):
    """Derivative chains, drift and input matrix of the design model (compiled).

    Parameters
    ----------
    x : ndarray, shape (13,)
        Plant state (:data:`fahvctl.model.physics.STATE_NAMES`).
    p : ndarray
        Parameter vector (:mod:`fahvctl.model.layout`); the design-model flags are implied.

    Returns
    -------
    chain : ndarray, shape (5,)
        ``(V', V'', h', h'', h''')`` [ft/s^2, ft/s^3, ft/s, ft/s^2, ft/s^3].
    fvec : ndarray, shape (2,)
        ``(f_V, f_h)`` [ft/s^3, ft/s^4].
    B : ndarray, shape (2, 2)
        Input matrix ``[[b11, b12], [b21, b22]]`` for the inputs ``(Phi_c, delta_e)``.

    Notes
    -----
    :func:`io_chain_into` writes the same 11 numbers (``OUTPUT_NAMES``) into a
    preallocated array, for use inside a numba loop without allocation.
    """
    out = np.empty(N_CHAIN)
    io_chain_into(x, p, out)
    chain = out[C_V_DOT : C_H_DDDOT + 1].copy()
    fvec = out[C_F_V : C_F_H + 1].copy()
    B = np.empty((2, 2))
    B[0, 0] = out[C_B11]
    B[0, 1] = out[C_B12]
    B[1, 0] = out[C_B21]
    B[1, 1] = out[C_B22]
    return chain, fvec, B


@dataclasses.dataclass(frozen=True, kw_only=True)
class IOChain:
    """The input-output linearization at one state, with names and units.

    Attributes
    ----------
    state : ndarray, shape (13,)
        Plant state it was evaluated at.
    V_dot, V_ddot : float
        V' [ft/s^2] and V'' [ft/s^3].
    h_dot, h_ddot, h_dddot : float
        h' [ft/s], h'' [ft/s^2], h''' [ft/s^3].
    f_V, f_h : float
        Input-free parts of V''' [ft/s^3] and h'''' [ft/s^4].
    B : ndarray, shape (2, 2)
        Input matrix for ``(Phi_c, delta_e)``.
    """

    state: np.ndarray
    V_dot: float
    V_ddot: float
    h_dot: float
    h_ddot: float
    h_dddot: float
    f_V: float
    f_h: float
    B: np.ndarray

    @property
    def det_B(self) -> float:
        """Determinant of B [ft^2/s^7/rad]."""
        return float(np.linalg.det(self.B))

    @property
    def cond_B(self) -> float:
        """2-norm condition number of B in fahvctl's units (unit-dependent, see
        :func:`input_matrix_map`)."""
        return float(np.linalg.cond(self.B))

    def highest_derivatives(self, inputs) -> np.ndarray:
        """``(V''', h'''')`` for inputs ``(Phi_c, delta_e)`` [ft/s^3, ft/s^4]."""
        return np.array([self.f_V, self.f_h]) + self.B @ np.asarray(inputs, dtype=float)


def evaluate(x, params: VehicleParameters | str | None = None) -> IOChain:
    """Evaluate the input-output linearization at a plant state.

    Parameters
    ----------
    x : array_like, shape (13,)
        Plant state.
    params : VehicleParameters or str, optional
        Parameter set, built-in name or path (default ``"flexible"``).

    Returns
    -------
    IOChain

    Examples
    --------
    >>> from fahvctl.model.trim import trim
    >>> tp = trim(7846.4, 85000.0, params="parker2007-rigid")
    >>> io = evaluate(tp.states, tp.params)
    >>> abs(io.h_dot) < 1e-9, io.B.shape
    (True, (2, 2))

    The chain is the design model's, which has no elevator drag, so at the full model's trim
    it sees the vehicle accelerate:

    >>> io.V_dot > 1.0
    True
    """
    p = resolve_parameters(params)
    xs = np.ascontiguousarray(x, dtype=float)
    if xs.shape != (13,):
        raise ValueError(f"x must have shape (13,), got {xs.shape}")
    out = np.empty(11)
    io_chain_into(xs, p.vector, out)
    return IOChain(
        state=xs.copy(),
        V_dot=float(out[0]),
        V_ddot=float(out[1]),
        h_dot=float(out[2]),
        h_ddot=float(out[3]),
        h_dddot=float(out[4]),
        f_V=float(out[5]),
        f_h=float(out[6]),
        B=out[7:11].reshape(2, 2).copy(),
    )


@dataclasses.dataclass(frozen=True, kw_only=True)
class InputMatrixMap:
    """det B and cond B over a (V, h, alpha) grid (the seed's Assumption 2).

    Attributes
    ----------
    velocities, altitudes, alphas : ndarray
        Grid axes [ft/s], [ft], [rad].
    det : ndarray, shape (n_V, n_h, n_alpha)
        det B [ft^2/s^7/rad].
    cond : ndarray, shape (n_V, n_h, n_alpha)
        2-norm condition number of B (in fahvctl's units: Phi_c [-], delta_e [rad],
        V''' [ft/s^3], h'''' [ft/s^4]; a change of units changes it).
    gamma, Q, Phi, Phi_dot : float
        The other state values held fixed [rad], [rad/s], [-], [1/s].
    worst_det_point : tuple of float
        ``(V, h, alpha)`` where ``|det B|`` is smallest.
    worst_cond_point : tuple of float
        ``(V, h, alpha)`` where cond B is largest.
    min_abs_det, max_cond : float
        The values there.
    nonsingular : bool
        det B keeps one sign over the grid and never vanishes (Assumption 2 on the grid).
    message : str
        A one-paragraph summary.
    params : VehicleParameters
        The parameter set.
    """

    velocities: np.ndarray
    altitudes: np.ndarray
    alphas: np.ndarray
    det: np.ndarray
    cond: np.ndarray
    gamma: float
    Q: float
    Phi: float
    Phi_dot: float
    worst_det_point: tuple[float, float, float]
    worst_cond_point: tuple[float, float, float]
    min_abs_det: float
    max_cond: float
    nonsingular: bool
    message: str
    params: VehicleParameters


@njit(**_JIT)
def _grid_b(vs, hs, alphas, gamma, Q, Phi, Phi_dot, p, out_b):
    x = np.zeros(13)
    buf = np.empty(N_CHAIN)
    x[X_GAMMA] = gamma
    x[X_Q] = Q
    x[X_PHI] = Phi
    x[X_PHI_DOT] = Phi_dot
    for i in range(vs.size):
        for j in range(hs.size):
            for k in range(alphas.size):
                x[X_V] = vs[i]
                x[X_H] = hs[j]
                x[X_ALPHA] = alphas[k]
                io_chain_into(x, p, buf)
                out_b[i, j, k, 0, 0] = buf[C_B11]
                out_b[i, j, k, 0, 1] = buf[C_B12]
                out_b[i, j, k, 1, 0] = buf[C_B21]
                out_b[i, j, k, 1, 1] = buf[C_B22]


def input_matrix_map(
    params: VehicleParameters | str | None = None,
    velocities=None,
    altitudes=None,
    alphas=None,
    *,
    gamma: float = 0.0,
    Q: float = 0.0,
    Phi: float | None = None,
    Phi_dot: float = 0.0,
) -> InputMatrixMap:
    """Map det B and cond B over a grid of V, h and alpha (Assumption 2 of the seed).

    Parameters
    ----------
    params : VehicleParameters or str, optional
        Parameter set (default ``"flexible"``).
    velocities, altitudes, alphas : array_like, optional
        Grid axes [ft/s], [ft], [rad]; default 21 points each across the parameter set's
        ``V_min..V_max``, ``h_min..h_max`` and ``alpha_min..alpha_max`` limits.
    gamma, Q, Phi_dot : float, optional
        Other states held fixed (default 0: level flight, no pitch rate, engine at rest).
    Phi : float, optional
        Fuel-equivalence ratio [-]; default the design-model trim value at the centre of the
        (V, h) grid.

    Returns
    -------
    InputMatrixMap

    Raises
    ------
    ValueError
        If ``Phi`` is not given and the centre of the grid cannot be trimmed.

    Examples
    --------
    >>> m = input_matrix_map("parker2007-rigid", [7500.0, 8000.0], [80e3, 90e3], [0.0, 0.05])
    >>> m.det.shape, m.nonsingular
    ((2, 2, 2), True)
    """
    p = resolve_parameters(params)

    def axis(values, lo, hi):
        if values is None:
            return np.linspace(p[lo], p[hi], 21)
        return np.atleast_1d(np.asarray(values, dtype=float))

    vs = axis(velocities, "V_min", "V_max")
    hs = axis(altitudes, "h_min", "h_max")
    als = axis(alphas, "alpha_min", "alpha_max")
    if Phi is None:
        from fahvctl.model.trim import trim

        v_c, h_c = float(np.median(vs)), float(np.median(hs))
        tp = trim(v_c, h_c, gamma, p.design_model())
        if not tp.success:
            raise ValueError(
                f"give Phi explicitly: no design-model trim at the grid centre ({tp.message})"
            )
        Phi = tp.Phi
    b = np.empty((vs.size, hs.size, als.size, 2, 2))
    _grid_b(vs, hs, als, float(gamma), float(Q), float(Phi), float(Phi_dot), p.vector, b)
    det = b[..., 0, 0] * b[..., 1, 1] - b[..., 0, 1] * b[..., 1, 0]
    with np.errstate(all="ignore"):
        cond = np.linalg.cond(b)
    cond = np.where(np.isfinite(cond), cond, np.inf)
    i_det = np.unravel_index(int(np.argmin(np.abs(det))), det.shape)
    i_cond = np.unravel_index(int(np.argmax(cond)), cond.shape)

    def point(idx):
        return (float(vs[idx[0]]), float(hs[idx[1]]), float(als[idx[2]]))

    signs = np.sign(det)
    nonsingular = bool(
        np.all(np.isfinite(det)) and np.all(signs == signs.flat[0]) and signs.flat[0] != 0
    )
    wd, wc = point(i_det), point(i_cond)
    message = (
        f"det B {'keeps one sign' if nonsingular else 'CHANGES SIGN OR VANISHES'} over "
        f"{det.size} grid points (V {vs.min():.0f}..{vs.max():.0f} ft/s, h {hs.min():.0f}.."
        f"{hs.max():.0f} ft, alpha {math.degrees(als.min()):.1f}..{math.degrees(als.max()):.1f}"
        f" deg, Phi = {Phi:.4f}); smallest |det B| = {abs(det[i_det]):.4g} at V = {wd[0]:.0f},"
        f" h = {wd[1]:.0f}, alpha = {math.degrees(wd[2]):.2f} deg; largest cond B = "
        f"{cond[i_cond]:.4g} at V = {wc[0]:.0f}, h = {wc[1]:.0f}, alpha = "
        f"{math.degrees(wc[2]):.2f} deg"
    )
    return InputMatrixMap(
        velocities=vs,
        altitudes=hs,
        alphas=als,
        det=det,
        cond=cond,
        gamma=float(gamma),
        Q=float(Q),
        Phi=float(Phi),
        Phi_dot=float(Phi_dot),
        worst_det_point=wd,
        worst_cond_point=wc,
        min_abs_det=float(abs(det[i_det])),
        max_cond=float(cond[i_cond]),
        nonsingular=nonsingular,
        message=message,
        params=p,
    )
