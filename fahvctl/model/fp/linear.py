"""Linearization of the first-principles plant at a trim: Jacobians, poles and zeros.

Central finite differences of the compiled derivative (step 1e-6 relative, 1e-7 absolute
floor); the zeros of h from delta_e by :func:`fahvctl.model.linearize.transmission_zeros`,
as for the curve-fit plant, so the two can be compared directly.
"""

from __future__ import annotations

import numpy as np

from fahvctl.model.fp import vehicle
from fahvctl.model.linearize import transmission_zeros

__all__ = ["fp_jacobians", "fp_poles_and_zeros"]


def fp_jacobians(model, x0, u0):
    """``(A, B)`` of the first-principles plant at state ``x0`` and input ``u0``."""
    q = model.vector
    x0 = np.asarray(x0, dtype=float)
    u0 = np.asarray(u0, dtype=float)
    A = np.zeros((13, 13))
    B = np.zeros((13, 2))
    for i in range(13):
        e = max(1e-6 * abs(x0[i]), 1e-7)
        xp, xm = x0.copy(), x0.copy()
        xp[i] += e
        xm[i] -= e
        A[:, i] = (vehicle.rhs(xp, u0, q) - vehicle.rhs(xm, u0, q)) / (2 * e)
    for i in range(2):
        e = 1e-7
        up, um = u0.copy(), u0.copy()
        up[i] += e
        um[i] -= e
        B[:, i] = (vehicle.rhs(x0, up, q) - vehicle.rhs(x0, um, q)) / (2 * e)
    return A, B


def fp_poles_and_zeros(model, trim_point):
    """Poles and the finite zeros of h from delta_e at a first-principles trim.

    Returns
    -------
    tuple of ndarray
        ``(poles, zeros_h_delta_e)``, each sorted; zeros above 1e3 rad/s in magnitude
        (numerical infinity) dropped.
    """
    A, B = fp_jacobians(model, trim_point.states, trim_point.inputs)
    C = np.zeros((1, 13))
    C[0, 2] = 1.0
    z = transmission_zeros(A, B[:, [1]], C, np.zeros((1, 1)))
    z = z[np.abs(z) < 1e3]
    return np.sort_complex(np.linalg.eigvals(A)), np.sort_complex(z)
