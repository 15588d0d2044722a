"""Trim of the first-principles plant: level flight with Q = 0, Phi_dot = 0 and static modes.

The same equations and unknowns as :func:`fahvctl.model.trim.trim` (alpha, delta_e, Phi and
the three modal deflections; V' = gamma' = Q' = eta_i'' = 0), solved by bounded least
squares on the compiled first-principles derivative.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from scipy.optimize import least_squares

from fahvctl.model.fp import geometry as gx
from fahvctl.model.fp import vehicle
from fahvctl.model.fp.geometry import FirstPrinciplesModel

__all__ = ["FirstPrinciplesTrim", "trim_fp"]


@dataclasses.dataclass(frozen=True, kw_only=True)
class FirstPrinciplesTrim:
    """A first-principles trim point with its status.

    Attributes
    ----------
    velocity, altitude : float
        Flight condition [ft/s], [ft].
    states : ndarray, shape (13,)
        Plant state (:data:`fahvctl.model.physics.STATE_NAMES`).
    inputs : ndarray, shape (2,)
        ``(Phi_c, delta_e)``.
    residual_norm : float
        Scaled residual norm.
    success : bool
        Residual below 1e-8 and the combustor not choked.
    message : str
        What happened.
    choked : bool
        Whether the trim needs the combustor at thermal choking.
    """

    velocity: float
    altitude: float
    states: np.ndarray
    inputs: np.ndarray
    residual_norm: float
    success: bool
    message: str
    choked: bool

    @property
    def alpha(self) -> float:
        """Angle of attack [rad]."""
        return float(self.states[3])

    @property
    def delta_e(self) -> float:
        """Elevator [rad]."""
        return float(self.inputs[1])

    @property
    def Phi(self) -> float:  # noqa: N802 - the literature's symbol
        """Fuel-equivalence ratio [-]."""
        return float(self.inputs[0])

    @property
    def eta(self) -> np.ndarray:
        """Modal deflections."""
        return self.states[[5, 7, 9]].copy()


def _state(z, velocity, altitude):
    x = np.zeros(13)
    x[0] = velocity
    x[2] = altitude
    x[3] = z[0]
    x[5], x[7], x[9] = z[3], z[4], z[5]
    x[11] = z[2]
    return x


def trim_fp(
    model: FirstPrinciplesModel,
    velocity: float,
    altitude: float,
    *,
    guess=(0.026, 0.17, 0.2),
) -> FirstPrinciplesTrim:
    """Trim the first-principles plant in level flight.

    Parameters
    ----------
    model : FirstPrinciplesModel
        The model (its ``flexible`` flag is used).
    velocity, altitude : float
        Flight condition [ft/s], [ft].
    guess : tuple of float
        Start for (alpha [rad], delta_e [rad], Phi) (about 1.5 deg, 10 deg, 0.2).

    Returns
    -------
    FirstPrinciplesTrim
    """
    q = model.vector
    w2 = np.array([q[gx.P_OMEGA_1], q[gx.P_OMEGA_2], q[gx.P_OMEGA_3]]) ** 2
    out = np.empty(13)
    scale = np.array([1.0, 1e-3 * velocity, 1.0])

    def residual(z):
        x = _state(z, velocity, altitude)
        u = np.array([z[2], z[1]])
        vehicle.derivatives_into(x, u, q, out)
        r = np.array(
            [out[0] / scale[0], out[1] * scale[1], out[4] * 10.0, *(out[[6, 8, 10]] / w2)]
        )
        return np.where(np.isfinite(r), r, 1e6)

    lo = [math.radians(-5), math.radians(-20), 0.0, -20.0, -20.0, -20.0]
    hi = [math.radians(10), math.radians(20), 1.5, 20.0, 20.0, 20.0]
    z0 = np.array([guess[0], guess[1], guess[2], 0.0, 0.0, 0.0])
    if model.flexible:
        # start from the rigid trim: its modal deflections are the static response to the
        # rigid loads, one step of the aeroelastic fixed point
        rigid = trim_fp(model.rigid(), velocity, altitude, guess=guess)
        z0 = np.array([rigid.alpha, rigid.delta_e, rigid.Phi, *np.clip(rigid.eta, -19, 19)])
    sol = least_squares(residual, z0, bounds=(lo, hi), xtol=1e-14, ftol=1e-14, gtol=1e-14)
    x = _state(sol.x, velocity, altitude)
    u = np.array([sol.x[2], sol.x[1]])
    r = vehicle.forces(velocity, altitude, x[3], 0.0, u[1], u[0], x[5], x[7], x[9], 0, 0, 0, q)
    choked = bool(r[8])
    norm = float(np.linalg.norm(residual(sol.x)))
    ok = norm < 1e-8 and not choked
    if ok:
        message = "trimmed"
    elif choked:
        message = "trim needs the combustor beyond thermal choking"
    else:
        message = f"no trim found (residual {norm:.3g})"
    return FirstPrinciplesTrim(
        velocity=velocity, altitude=altitude, states=x, inputs=u, residual_norm=norm,
        success=ok, message=message, choked=choked,
    )  # fmt: skip
