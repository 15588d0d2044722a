"""Calibration of the first-principles model's unknown constants to the confirmed rigid fit.

The geometry, gas and atmosphere are fixed (recalled or textbook values). The constants no
public source gives ([NF] in the research note) are fitted by bounded least squares so the
rigid first-principles forces match the confirmed Parker 2007 curve fit
(``parker2007-rigid``) over a grid inside the fit's trusted range
(:mod:`fahvctl.model.ranges`; alpha, delta_e, Phi) at the seed flight condition:

- ``combustion_efficiency`` and ``nozzle_area_ratio`` (engine; thrust),
- ``chord`` and ``x_center`` (elevator; C_L^de, c_e),
- ``x_cg`` (moment reference; C_M).

The wall temperature (friction level) is not calibrated: the shipped model is inviscid
(docs/first-principles.md s5).

Residuals are in coefficient units: lift, drag and thrust over q S, moment over q S c.
:func:`calibration_residuals` reports them per force over the grid, so the study can show
where the first-principles physics and the curve fit disagree (docs/first-principles.md s5).
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.optimize import least_squares

from fahvctl.model import physics
from fahvctl.model.fp import vehicle
from fahvctl.model.fp.geometry import FirstPrinciplesModel
from fahvctl.model.parameters import VehicleParameters

__all__ = [
    "CALIBRATED",
    "SEED_CONDITION",
    "Calibration",
    "calibration_grid",
    "force_table",
    "calibration_residuals",
    "calibrate",
]

SEED_CONDITION = (7710.0, 85000.0)
"""The seed study's flight condition: V [ft/s], h [ft] (the seed's initial trim,
``designs/wang2013.toml`` ``[operating_point]``)."""

CALIBRATED = {
    "combustion_efficiency": (0.2, 1.0),
    "nozzle_area_ratio": (2.0, 12.0),
    "chord": (3.0, 30.0),
    "x_center": (60.0, 100.0),
    "x_cg": (35.0, 75.0),
}
"""The calibrated constants and their physical bounds (file units)."""


def calibration_grid(params: VehicleParameters) -> np.ndarray:
    """(alpha [rad], delta_e [rad], Phi) points inside the fit's trusted range.

    alpha spans the lower 3/4 of ``[alpha_min, alpha_max]`` (the curve fits are used near
    trim, 1-3 deg); delta_e the middle of its limits; Phi from 0.1 to 0.6, below thermal
    choking of the calibrated engine.
    """
    a_lo, a_hi = params["alpha_min"], params["alpha_max"]
    alphas = np.linspace(0.6 * a_lo, 0.7 * a_hi, 6)
    des = np.linspace(0.6 * params["delta_e_min"], 0.8 * params["delta_e_max"], 5)
    phis = np.array([0.1, 0.3, 0.6])
    grid = np.array([(a, d, f) for a in alphas for d in des for f in phis])
    return grid


def force_table(model_vector, grid, velocity, altitude):
    """Lift, drag, thrust, moment and modal forces of the first-principles model on a grid.

    Returns
    -------
    ndarray, shape (n, 8)
        ``L, D, T, M, N1, N2, N3, choked`` per point (rigid body at rest: Q = 0, eta = 0).
    """
    out = np.empty((len(grid), 8))
    for k, (a, d, f) in enumerate(grid):
        r = vehicle.forces(velocity, altitude, a, 0.0, d, f, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0,
                           model_vector)  # fmt: skip
        out[k] = (*r[1:8], r[8])
    return out


def _curve_fit_table(params, grid, velocity, altitude):
    p = params.vector
    out = np.empty((len(grid), 5))
    for k, (a, d, f) in enumerate(grid):
        r = physics.forces(velocity, altitude, a, d, f, 0.0, 0.0, 0.0, p)
        out[k] = (r[0], r[1], r[2], r[3], r[4])
    return out


def calibration_residuals(
    model: FirstPrinciplesModel,
    params: VehicleParameters,
    *,
    velocity: float = SEED_CONDITION[0],
    altitude: float = SEED_CONDITION[1],
    grid=None,
) -> dict:
    """Differences first-principles minus curve fit, in coefficient units, per force.

    Returns
    -------
    dict
        ``{"lift"|"drag"|"thrust"|"moment": ndarray}`` over the grid, plus ``"grid"``,
        ``"choked"`` (count of grid points at thermal choking) and ``"rms"`` per force.
    """
    grid = calibration_grid(params) if grid is None else grid
    fp = force_table(model.rigid().vector, grid, velocity, altitude)
    cf = _curve_fit_table(params, grid, velocity, altitude)
    qs = cf[:, 0] * params["reference_area"]
    c = params["mean_chord"]
    res = {
        "lift": (fp[:, 0] - cf[:, 1]) / qs,
        "drag": (fp[:, 1] - cf[:, 2]) / qs,
        "thrust": (fp[:, 2] - cf[:, 3]) / qs,
        "moment": (fp[:, 3] - cf[:, 4]) / (qs * c),
    }
    out = dict(res)
    out["grid"] = grid
    out["choked"] = int(fp[:, 7].sum())
    out["rms"] = {k: float(np.sqrt(np.mean(v**2))) for k, v in res.items()}
    return out


@dataclasses.dataclass(frozen=True, kw_only=True)
class Calibration:
    """A calibration result.

    Attributes
    ----------
    values : dict
        The calibrated constants (file units).
    model : FirstPrinciplesModel
        The model with them.
    rms : dict
        RMS residual per force, in coefficient units.
    success : bool
        The optimizer's status.
    message : str
        The optimizer's message.
    """

    values: dict
    model: FirstPrinciplesModel
    rms: dict
    success: bool
    message: str


def calibrate(
    model: FirstPrinciplesModel,
    params: VehicleParameters,
    *,
    names=tuple(CALIBRATED),
    velocity: float = SEED_CONDITION[0],
    altitude: float = SEED_CONDITION[1],
) -> Calibration:
    """Fit ``names`` (of :data:`CALIBRATED`) to the rigid curve fit by least squares.

    Parameters
    ----------
    model : FirstPrinciplesModel
        Start values (the file's).
    params : VehicleParameters
        The curve fit to match (``parker2007-rigid``).
    names : tuple of str
        Which constants to fit.
    velocity, altitude : float
        Flight condition [ft/s], [ft].

    Returns
    -------
    Calibration
    """
    grid = calibration_grid(params)
    names = tuple(names)
    lo = np.array([CALIBRATED[n][0] for n in names])
    hi = np.array([CALIBRATED[n][1] for n in names])
    z0 = np.clip(np.array([model[n] for n in names]), lo, hi)

    def residual(z):
        m = model.with_values(**dict(zip(names, z, strict=True)))
        r = calibration_residuals(m, params, velocity=velocity, altitude=altitude, grid=grid)
        return np.concatenate([r["lift"], r["drag"], r["thrust"], r["moment"]])

    sol = least_squares(residual, z0, bounds=(lo, hi), x_scale=hi - lo, diff_step=1e-4)
    values = {n: float(v) for n, v in zip(names, sol.x, strict=True)}
    fitted = model.with_values(**values)
    rms = calibration_residuals(fitted, params, velocity=velocity, altitude=altitude)["rms"]
    return Calibration(
        values=values, model=fitted, rms=rms, success=bool(sol.success), message=sol.message
    )
