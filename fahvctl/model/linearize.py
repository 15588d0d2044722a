"""Linearization at a trim, modal analysis and transmission zeros.

The Jacobians are central differences of the compiled physics with per-variable scaled
steps (each step is ``1e-6`` of the variable's typical magnitude), which is second-order
accurate and scale-aware; python-control's :func:`control.linearize` uses one absolute
forward step for every variable (docs/python-control.md s7). The tests compare the two.
"""

from __future__ import annotations

import dataclasses

import control as ct
import numpy as np
import scipy.linalg

from fahvctl.model import physics
from fahvctl.model.parameters import VehicleParameters
from fahvctl.model.trim import TrimPoint

__all__ = ["Mode", "LinearModel", "linearize", "jacobians", "transmission_zeros"]

# Typical magnitudes for the finite-difference steps (state order, then inputs).
_STATE_SCALE = np.array([100.0, 0.01, 100.0, 0.01, 0.01, 0.1, 1.0, 0.1, 1.0, 0.01, 1.0, 0.1, 0.1])
_INPUT_SCALE = np.array([0.1, 0.01])
_REL_STEP = 1e-6

MARGINAL_TOLERANCE = 1e-6
"""|Re(pole)| [rad/s] below which a pole counts as marginal (finite-difference round-off)."""


@dataclasses.dataclass(frozen=True, kw_only=True)
class Mode:
    """One pole (or complex pair) of the linearization.

    Attributes
    ----------
    pole : complex
        Pole [rad/s] (the one with non-negative imaginary part for a pair).
    frequency : float
        Natural frequency ``|pole|`` [rad/s].
    damping : float
        Damping ratio ``-Re(pole)/|pole|`` (1 for a real stable pole, -1 for real unstable).
    classification : str
        ``short period``, ``phugoid``, ``altitude``, ``engine``, ``elastic mode i`` or
        ``other``.
    """

    pole: complex
    frequency: float
    damping: float
    classification: str

    @property
    def stable(self) -> bool:
        """True when the real part is negative (beyond round-off)."""
        return self.pole.real < -MARGINAL_TOLERANCE

    @property
    def marginal(self) -> bool:
        """True for a pole on the imaginary axis up to round-off (e.g. the altitude mode)."""
        return abs(self.pole.real) <= MARGINAL_TOLERANCE


@dataclasses.dataclass(frozen=True, kw_only=True)
class LinearModel:
    """A named linear model at a trim point, with its modal analysis.

    Attributes
    ----------
    system : control.StateSpace
        States, inputs and outputs named as the plant's.
    trim_point : TrimPoint
        Where the model was taken.
    modes : tuple of Mode
        Classified poles.
    zeros_vh : ndarray
        Transmission zeros of (V, h) from (Phi_c, delta_e) [rad/s].
    zeros_h_delta_e : ndarray
        Transmission zeros of h from delta_e alone [rad/s].
    method : str
        How the Jacobians were computed.
    """

    system: ct.StateSpace
    trim_point: TrimPoint
    modes: tuple[Mode, ...]
    zeros_vh: np.ndarray
    zeros_h_delta_e: np.ndarray
    method: str

    @property
    def poles(self) -> np.ndarray:
        """All eigenvalues of A [rad/s]."""
        return np.linalg.eigvals(self.system.A)

    def non_minimum_phase(self) -> bool:
        """True when h from delta_e has a zero in the open right half plane."""
        return bool(np.any(self.zeros_h_delta_e.real > 1e-9))

    def as_dict(self) -> dict:
        """JSON-ready summary; the keys are those of ``fahvctl linearize --json``."""

        def pairs(values):
            return [[float(np.real(v)), float(np.imag(v))] for v in values]

        return {
            "velocity": self.trim_point.velocity,
            "altitude": self.trim_point.altitude,
            "poles": pairs(self.poles),
            "modes": [
                {
                    "pole": [m.pole.real, m.pole.imag],
                    "frequency": m.frequency,
                    "damping": m.damping,
                    "classification": m.classification,
                }
                for m in self.modes
            ],
            "transmission_zeros": {
                "V,h from Phi_c,delta_e": pairs(self.zeros_vh),
                "h from delta_e": pairs(self.zeros_h_delta_e),
            },
            "non_minimum_phase_h_delta_e": self.non_minimum_phase(),
            "method": self.method,
            "model": self.trim_point.params.provenance(),
        }


def jacobians(x0: np.ndarray, u0: np.ndarray, params: VehicleParameters):
    """Central-difference Jacobians of the plant dynamics and outputs.

    Parameters
    ----------
    x0 : ndarray, shape (13,)
        State.
    u0 : ndarray, shape (2,)
        Input.
    params : VehicleParameters
        Parameter set.

    Returns
    -------
    A, B, C, D : ndarray
        ``df/dx``, ``df/du``, ``dy/dx``, ``dy/du``.
    """
    vec = params.vector
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)
    n, m = x0.size, u0.size
    ny = physics.N_OUTPUTS
    A = np.empty((n, n))
    C = np.empty((ny, n))
    B = np.empty((n, m))
    D = np.empty((ny, m))
    for i in range(n):
        step = _REL_STEP * max(abs(x0[i]), _STATE_SCALE[i])
        xp, xm = x0.copy(), x0.copy()
        xp[i] += step
        xm[i] -= step
        A[:, i] = (physics.rhs(xp, u0, vec) - physics.rhs(xm, u0, vec)) / (2 * step)
        C[:, i] = (physics.outputs(xp, u0, vec) - physics.outputs(xm, u0, vec)) / (2 * step)
    for j in range(m):
        step = _REL_STEP * max(abs(u0[j]), _INPUT_SCALE[j])
        up, um = u0.copy(), u0.copy()
        up[j] += step
        um[j] -= step
        B[:, j] = (physics.rhs(x0, up, vec) - physics.rhs(x0, um, vec)) / (2 * step)
        D[:, j] = (physics.outputs(x0, up, vec) - physics.outputs(x0, um, vec)) / (2 * step)
    return A, B, C, D


def transmission_zeros(A, B, C, D) -> np.ndarray:
    """Finite invariant zeros of a square system (generalized eigenvalues of Rosenbrock's
    system matrix).

    Parameters
    ----------
    A, B, C, D : array_like
        State-space matrices with as many outputs as inputs.

    Returns
    -------
    ndarray
        Finite zeros, sorted by real part [rad/s].
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    n, m = B.shape
    if C.shape[0] != m:
        raise ValueError(f"system must be square, got {C.shape[0]} outputs and {m} inputs")
    top = np.hstack([A, B])
    bottom = np.hstack([C, D])
    M = np.vstack([top, bottom])
    N = np.zeros_like(M)
    N[:n, :n] = np.eye(n)
    with np.errstate(all="ignore"):
        vals = scipy.linalg.eigvals(M, N)
    vals = vals[np.isfinite(vals) & (np.abs(vals) < 1e8)]
    return np.sort_complex(vals)


def _classify(poles: np.ndarray, params: VehicleParameters) -> tuple[Mode, ...]:
    omegas = [params["omega_1"], params["omega_2"], params["omega_3"]]
    wn, zn = params["omega_n"], params["zeta_n"]
    modes = []
    for pole in poles:
        if pole.imag < -1e-12:
            continue  # one entry per complex pair
        freq = abs(pole)
        if pole.imag > 1e-12:
            damping = -pole.real / freq
        else:
            damping = 1.0 if pole.real < 0 else -1.0
        label = "other"
        if pole.imag > 1e-12:
            near = [i for i, w in enumerate(omegas) if abs(freq - w) < 0.25 * w]
            if near and damping < 0.2:
                label = f"elastic mode {near[0] + 1}"
            elif abs(freq - wn) < 0.25 * wn and abs(damping - zn) < 0.2:
                label = "engine"
            elif freq < 0.5:
                label = "phugoid"
        else:
            if abs(freq - wn) < 0.5 * wn and pole.real < 0 and freq > 0.5 and zn >= 1.0:
                label = "engine"
            elif freq >= 0.5:
                label = "short period"
            elif freq < 1e-3:
                label = "altitude"
            else:
                label = "phugoid"
        modes.append(
            Mode(pole=complex(pole), frequency=float(freq), damping=float(damping),
                 classification=label)
        )  # fmt: skip
    return tuple(sorted(modes, key=lambda md: md.frequency))


def linearize(plant, trim_point: TrimPoint) -> LinearModel:
    """Linearize the plant at a trim point.

    Parameters
    ----------
    plant : control.NonlinearIOSystem or VehicleParameters or None
        A system from :func:`fahvctl.plant_system` (its parameter set is used), a parameter
        set, or ``None`` for the trim point's own parameter set.
    trim_point : TrimPoint
        A successful trim.

    Returns
    -------
    LinearModel

    Raises
    ------
    ValueError
        If the trim did not succeed.

    Examples
    --------
    >>> from fahvctl import trim
    >>> lm = linearize(None, trim(7846.4, 85000.0, params="parker2007-rigid"))
    >>> lm.non_minimum_phase()
    True
    """
    if not trim_point.success:
        raise ValueError(f"cannot linearize at a failed trim: {trim_point.message}")
    if plant is None:
        params = trim_point.params
    elif isinstance(plant, VehicleParameters):
        params = plant
    else:
        params = getattr(plant, "fahv_parameters", None)
        if params is None:
            raise TypeError("plant must come from fahvctl.plant_system or be a parameter set")
    A, B, C, D = jacobians(trim_point.states, trim_point.inputs, params)
    sys = ct.ss(
        A,
        B,
        C,
        D,
        states=list(physics.STATE_NAMES),
        inputs=list(physics.INPUT_NAMES),
        outputs=list(physics.OUTPUT_NAMES),
        name=f"fahv_lin_{params.name}",
    )
    iv, ih = physics.OUTPUT_NAMES.index("V"), physics.OUTPUT_NAMES.index("h")
    zeros_vh = transmission_zeros(A, B, C[[iv, ih]], D[[iv, ih]])
    zeros_h = transmission_zeros(A, B[:, [1]], C[[ih]], D[[ih]][:, [1]])
    return LinearModel(
        system=sys,
        trim_point=trim_point,
        modes=_classify(np.linalg.eigvals(A), params),
        zeros_vh=zeros_vh,
        zeros_h_delta_e=zeros_h,
        method=f"central differences, relative step {_REL_STEP:g} of max(|x|, typical scale)",
    )
