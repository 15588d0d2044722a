"""Forces, moment and modal forces of the first-principles vehicle, and its plant derivative.

Compiled (numba) so the first-principles plant can run inside the compiled closed loop.
Body axes: x aft from the nose, z up; the free stream comes at ``alpha`` from below. Panels
(docs/first-principles.md s3):

- upper surface, forebody part (nose to the inlet station) and aft part, shock or expansion
  from the free stream, the aft part turned from the fore part's state;
- forebody ramp: the oblique shock whose state enters the inlet;
- cowl underside: shock or expansion from the free stream;
- engine: :func:`fahvctl.model.fp.scramjet.engine`, capture by
  :func:`~fahvctl.model.fp.scramjet.capture_height`;
- aftbody (external nozzle): the Chavez-Schmidt pressure decay from the nozzle exit to
  ambient;
- elevator: a flat plate in the free stream, shock on one face, expansion on the other.

Each panel's angle includes the beam's mean slope over it (``P_FLEX``), each panel pressure
the local piston-theory correction for the surface's normal velocity from pitch rate and
modal velocity (``P_PISTON``), and each panel Eckert friction (``P_VISCOUS``). Bookkeeping of
the split the curve fit needs: the thrust is the engine's stream-thrust change plus the
aftbody's axial force; every other force is aerodynamic; the moment is the total.
"""

from math import atan, cos, exp, sin, sqrt, tan

import numpy as np
from numba import njit

from fahvctl.model import layout, physics
from fahvctl.model.fp import gasdyn, scramjet
from fahvctl.model.fp import geometry as gx

__all__ = ["OFFSET", "forces", "derivatives_into", "rhs_into", "rhs", "outputs"]

OFFSET = layout.N_PARAMETERS
"""The engine plant's vector is a curve-fit set's vector (limits, divergence checks)
followed by the first-principles vector: :func:`rhs_into` reads from here."""

_JIT = {"cache": True, "error_model": "numpy"}
_JIT_INLINE = {**_JIT, "inline": "always"}


@njit(**_JIT_INLINE)
def _modal(q, entry, e1, e2, e3):
    """Sum over the three modes of the modal datum ``entry`` times the coordinates."""
    b = gx.P_MODES + entry
    n = gx.N_MODE_DATA
    return q[b] * e1 + q[b + n] * e2 + q[b + 2 * n] * e3


@njit(**_JIT_INLINE)
def _turned(M, p, T, theta, g):
    pr, Tr, M2 = gasdyn.turn(M, theta, g)
    return M2, p * pr, T * Tr


@njit(**_JIT_INLINE)
def _shear(q, M, p, T, length, g, R):
    """Mean wall shear [lbf/ft^2] on a panel (Eckert), zero when friction is off."""
    if q[gx.P_VISCOUS] == 0.0:
        return 0.0
    cf = gasdyn.eckert_skin_friction(M, T, p, length, q[gx.P_T_WALL], g, R)
    return cf * 0.5 * g * p * M * M


@njit(**_JIT_INLINE)
def _piston(q, p, T, normal_velocity, g, R):
    if q[gx.P_PISTON] == 0.0:
        return p
    return p * gasdyn.piston_pressure_ratio(normal_velocity, sqrt(g * R * T), g)


@njit(**_JIT)
def forces(V, h, alpha, Q, delta_e, Phi, eta1, eta2, eta3, eta1_dot, eta2_dot, eta3_dot, q):
    """Dynamic pressure, lift, drag, thrust, moment and modal forces.

    Parameters
    ----------
    V : float
        True airspeed [ft/s].
    h : float
        Altitude [ft].
    alpha : float
        Angle of attack [rad].
    Q : float
        Pitch rate [rad/s] (piston theory only).
    delta_e : float
        Elevator deflection [rad], trailing edge down positive.
    Phi : float
        Fuel-equivalence ratio [-].
    eta1, eta2, eta3 : float
        Modal coordinates [ft sqrt(slug/ft)] (mass-normalized modes).
    eta1_dot, eta2_dot, eta3_dot : float
        Modal velocities (piston theory only).
    q : ndarray
        First-principles vector (:mod:`fahvctl.model.fp.geometry`).

    Returns
    -------
    tuple of float
        ``(qbar, L, D, T, M, N1, N2, N3, choked, mach)``: dynamic pressure [lbf/ft^2], lift,
        drag and thrust [lbf/ft], pitching moment about the centre of gravity [lbf ft/ft],
        generalized modal forces, 1.0 when the combustor was capped at thermal choking, and
        the free-stream Mach number.
    """
    g = q[gx.P_GAMMA]
    R = q[gx.P_R]
    T_inf = q[gx.P_T_H0] + q[gx.P_LAPSE] * (h - q[gx.P_H0])
    rho = q[gx.P_RHO0] * exp(-(h - q[gx.P_H0]) / q[gx.P_HS])
    p_inf = rho * R * T_inf
    M = V / sqrt(g * R * T_inf)
    qbar = 0.5 * rho * V * V
    L = q[gx.P_L]
    L1 = q[gx.P_L1]
    Le = q[gx.P_LE]
    L2 = q[gx.P_L2]
    tu = q[gx.P_TAU_U]
    tl = q[gx.P_TAU_L]
    xcg = q[gx.P_X_CG]
    zcg = q[gx.P_Z_CG]
    flex = q[gx.P_FLEX]

    # beam deflections [ft] and mean slopes of the panels
    w_nose = flex * _modal(q, gx.M_NOSE, eta1, eta2, eta3)
    w_inlet = flex * _modal(q, gx.M_INLET, eta1, eta2, eta3)
    w_exit = flex * _modal(q, gx.M_EXIT, eta1, eta2, eta3)
    w_tail = flex * _modal(q, gx.M_TAIL, eta1, eta2, eta3)
    slope_fore = (w_inlet - w_nose) / L1
    slope_upper_aft = (w_tail - w_inlet) / (L - L1)
    slope_cowl = (w_exit - w_inlet) / Le
    slope_aft = (w_tail - w_exit) / L2
    slope_elevator = flex * _modal(q, gx.M_ELEVATOR_SLOPE, eta1, eta2, eta3)
    # surface velocities (up) [ft/s] for piston theory: pitch rate plus modal velocity
    wd_fore = flex * _modal(q, gx.M_MEAN_FOREBODY, eta1_dot, eta2_dot, eta3_dot)
    wd_upper_aft = flex * _modal(q, gx.M_MEAN_UPPER_AFT, eta1_dot, eta2_dot, eta3_dot)
    wd_cowl = flex * _modal(q, gx.M_MEAN_COWL, eta1_dot, eta2_dot, eta3_dot)
    wd_elevator = flex * _modal(q, gx.M_ELEVATOR, eta1_dot, eta2_dot, eta3_dot)

    z_ramp = -L1 * tan(tl)
    z_lip = z_ramp - q[gx.P_H_INLET]
    x_exit = L1 + Le
    z_tail = L * tan(tu)

    fx = 0.0  # aerodynamic force, body x (aft) [lbf/ft]
    fz = 0.0  # aerodynamic force, body z (up)
    mom = 0.0  # total moment about the c.g., nose up
    n1 = 0.0
    n2 = 0.0
    n3 = 0.0

    # --- upper surface, forebody part
    psi = tu + slope_fore
    Mu, pu, Tu = _turned(M, p_inf, T_inf, psi - alpha, g)
    ell = L1 / cos(tu)
    xm = 0.5 * L1
    zm = 0.5 * L1 * tan(tu)
    pp = _piston(q, pu, Tu, -Q * (xm - xcg) + wd_fore, g, R)
    tau = _shear(q, Mu, pu, Tu, ell, g, R)
    px = (pp - p_inf) * ell * sin(psi) + tau * ell * cos(psi)
    pz = -(pp - p_inf) * ell * cos(psi) + tau * ell * sin(psi)
    fx += px
    fz += pz
    mom += -(xm - xcg) * pz + (zm - zcg) * px
    n1 += pz * q[gx.P_MODES + gx.M_MEAN_FOREBODY]
    n2 += pz * q[gx.P_MODES + gx.N_MODE_DATA + gx.M_MEAN_FOREBODY]
    n3 += pz * q[gx.P_MODES + 2 * gx.N_MODE_DATA + gx.M_MEAN_FOREBODY]

    # --- upper surface, aft part (turned from the forebody part's state)
    psi2 = tu + slope_upper_aft
    Mu2, pu2, Tu2 = _turned(Mu, pu, Tu, psi2 - psi, g)
    ell = (L - L1) / cos(tu)
    xm = 0.5 * (L1 + L)
    zm = 0.5 * (L1 + L) * tan(tu)
    pp = _piston(q, pu2, Tu2, -Q * (xm - xcg) + wd_upper_aft, g, R)
    tau = _shear(q, Mu2, pu2, Tu2, ell, g, R)
    px = (pp - p_inf) * ell * sin(psi2) + tau * ell * cos(psi2)
    pz = -(pp - p_inf) * ell * cos(psi2) + tau * ell * sin(psi2)
    fx += px
    fz += pz
    mom += -(xm - xcg) * pz + (zm - zcg) * px
    n1 += pz * q[gx.P_MODES + gx.M_MEAN_UPPER_AFT]
    n2 += pz * q[gx.P_MODES + gx.N_MODE_DATA + gx.M_MEAN_UPPER_AFT]
    n3 += pz * q[gx.P_MODES + 2 * gx.N_MODE_DATA + gx.M_MEAN_UPPER_AFT]

    # --- forebody ramp (lower surface)
    psi_r = -tl + slope_fore
    theta_r = alpha - psi_r
    if theta_r > 0.0:
        pr, Tr, Mr, beta = gasdyn.oblique_shock(M, theta_r, g)
    else:
        pr, Tr, Mr = gasdyn.expansion(M, -theta_r, g)
        beta = np.arcsin(1.0 / M)
    p_r = p_inf * pr
    T_r = T_inf * Tr
    ell = L1 / cos(tl)
    xm = 0.5 * L1
    zm = 0.5 * z_ramp
    pp = _piston(q, p_r, T_r, Q * (xm - xcg) - wd_fore, g, R)
    tau = _shear(q, Mr, p_r, T_r, ell, g, R)
    px = -(pp - p_inf) * ell * sin(psi_r) + tau * ell * cos(psi_r)
    pz = (pp - p_inf) * ell * cos(psi_r) + tau * ell * sin(psi_r)
    fx += px
    fz += pz
    mom += -(xm - xcg) * pz + (zm - zcg) * px
    n1 += pz * q[gx.P_MODES + gx.M_MEAN_FOREBODY]
    n2 += pz * q[gx.P_MODES + gx.N_MODE_DATA + gx.M_MEAN_FOREBODY]
    n3 += pz * q[gx.P_MODES + 2 * gx.N_MODE_DATA + gx.M_MEAN_FOREBODY]

    # --- cowl underside (lower surface)
    psi_c = slope_cowl
    Mc, pc, Tc = _turned(M, p_inf, T_inf, alpha - psi_c, g)
    ell = Le
    xm = L1 + 0.5 * Le
    zm = z_lip
    pp = _piston(q, pc, Tc, Q * (xm - xcg) - wd_cowl, g, R)
    tau = _shear(q, Mc, pc, Tc, ell, g, R)
    px = -(pp - p_inf) * ell * sin(psi_c) + tau * ell * cos(psi_c)
    pz = (pp - p_inf) * ell * cos(psi_c) + tau * ell * sin(psi_c)
    fx += px
    fz += pz
    mom += -(xm - xcg) * pz + (zm - zcg) * px
    n1 += pz * q[gx.P_MODES + gx.M_MEAN_COWL]
    n2 += pz * q[gx.P_MODES + gx.N_MODE_DATA + gx.M_MEAN_COWL]
    n3 += pz * q[gx.P_MODES + 2 * gx.N_MODE_DATA + gx.M_MEAN_COWL]

    # --- engine
    h_cap, _ = scramjet.capture_height(alpha - slope_fore, beta, tl, L1, -z_lip)
    mass_flow = rho * V * h_cap
    M1, p1, T1 = Mr, p_r, T_r
    inflow = psi_c - psi_r
    if q[gx.P_COWL_TURN] != 0.0:
        M1, p1, T1 = _turned(Mr, p_r, T_r, inflow, g)
        inflow = 0.0
    thrust_engine, Me, pe, Te, M3, choked = scramjet.engine(
        M1, p1, T1, inflow, mass_flow, Phi, q[gx.P_AD], q[gx.P_AN], q[gx.P_ETA_C],
        q[gx.P_F_ST], q[gx.P_HF], p_inf, g, R,
    )  # fmt: skip
    mom += (q[gx.P_Z_ENGINE] - zcg) * (-thrust_engine)

    # --- aftbody: Chavez-Schmidt pressure decay p = pe / (1 + (s/l)(pe/p_inf - 1))
    psi_ar = atan((z_tail - z_ramp) / L2)
    psi_a = psi_ar + slope_aft
    ell = L2 / cos(psi_ar)
    ratio = pe / p_inf - 1.0
    fx_aft = 0.0
    for k in range(gx.N_AFT_QUADRATURE):
        xi = gx.AFT_GAUSS_POINTS[k]
        wq = 0.5 * ell * gx.AFT_GAUSS_WEIGHTS[k]
        s = 0.5 * ell * (xi + 1.0)
        dp = pe / (1.0 + s / ell * ratio) - p_inf
        px = -dp * sin(psi_a) * wq
        pz = dp * cos(psi_a) * wq
        xq = x_exit + s * cos(psi_ar)
        zq = z_ramp + s * sin(psi_ar)
        fx_aft += px
        fz += pz
        mom += -(xq - xcg) * pz + (zq - zcg) * px
        n1 += pz * q[gx.P_MODES + gx.M_AFT_QUADRATURE + k]
        n2 += pz * q[gx.P_MODES + gx.N_MODE_DATA + gx.M_AFT_QUADRATURE + k]
        n3 += pz * q[gx.P_MODES + 2 * gx.N_MODE_DATA + gx.M_AFT_QUADRATURE + k]

    # --- elevator: flat plate, trailing edge down for delta_e > 0
    psi_e = -delta_e + slope_elevator
    theta_e = alpha - psi_e
    xm = q[gx.P_EL_X]
    zm = q[gx.P_EL_Z]
    chord = q[gx.P_EL_CHORD]
    v_up = -Q * (xm - xcg) + wd_elevator
    Ml, pl, Tl = _turned(M, p_inf, T_inf, theta_e, g)
    Mv, pv, Tv = _turned(M, p_inf, T_inf, -theta_e, g)
    pl = _piston(q, pl, Tl, -v_up, g, R)
    pv = _piston(q, pv, Tv, v_up, g, R)
    tau = _shear(q, Ml, pl, Tl, chord, g, R) + _shear(q, Mv, pv, Tv, chord, g, R)
    px = -(pl - pv) * chord * sin(psi_e) + tau * chord * cos(psi_e)
    pz = (pl - pv) * chord * cos(psi_e) + tau * chord * sin(psi_e)
    fx += px
    fz += pz
    mom += -(xm - xcg) * pz + (zm - zcg) * px
    n1 += pz * q[gx.P_MODES + gx.M_ELEVATOR]
    n2 += pz * q[gx.P_MODES + gx.N_MODE_DATA + gx.M_ELEVATOR]
    n3 += pz * q[gx.P_MODES + 2 * gx.N_MODE_DATA + gx.M_ELEVATOR]

    thrust = thrust_engine - fx_aft
    lift = -fx * sin(alpha) + fz * cos(alpha)
    drag = fx * cos(alpha) + fz * sin(alpha)
    return qbar, lift, drag, thrust, mom, n1, n2, n3, 1.0 if choked else 0.0, M


@njit(**_JIT)
def derivatives_into(x, u, q, out):
    """Write the 13 state derivatives of the first-principles plant into ``out``.

    The states and inputs are the curve-fit plant's
    (:data:`fahvctl.model.physics.STATE_NAMES`), and so are the rigid-body, modal and fuel
    system equations (docs/model.md s2); only the forces differ.

    Parameters
    ----------
    x : ndarray, shape (13,)
        Plant state.
    u : ndarray, shape (2,)
        ``(Phi_c, delta_e)``.
    q : ndarray
        First-principles vector.
    out : ndarray, shape (13,)
        Destination.
    """
    V = x[0]
    alpha = x[3]
    _, lift, drag, thrust, moment, n1, n2, n3, _, _ = forces(
        V, x[2], alpha, x[4], u[1], x[11], x[5], x[7], x[9], x[6], x[8], x[10], q
    )
    d = physics.motion(
        V, x[1], alpha, x[4], x[5], x[6], x[7], x[8], x[9], x[10], x[11], x[12], u[0],
        lift, drag, thrust, moment, n1, n2, n3,
        q[gx.P_MASS], q[gx.P_GRAVITY], q[gx.P_IYY], q[gx.P_ZETA_M],
        q[gx.P_OMEGA_1], q[gx.P_OMEGA_2], q[gx.P_OMEGA_3], q[gx.P_OMEGA_N], q[gx.P_ZETA_N],
    )  # fmt: skip
    for i in range(13):
        out[i] = d[i]


@njit(**_JIT_INLINE)
def rhs_into(x, u, pp, out):
    """The engine's plant seam: ``pp`` is a curve-fit vector followed by the
    first-principles vector (:data:`OFFSET`); same signature as
    :func:`fahvctl.model.physics.rhs_into`."""
    derivatives_into(x, u, pp[OFFSET:], out)


@njit(**_JIT)
def rhs(x, u, q):
    """Plant state derivative as a new array (``q``: the first-principles vector)."""
    out = np.empty(13)
    derivatives_into(x, u, q, out)
    return out


@njit(**_JIT)
def outputs(x, u, q):
    """Plant outputs in :data:`fahvctl.model.physics.OUTPUT_NAMES` order (canard: zero)."""
    qbar, lift, drag, thrust, moment, _, _, _, _, _ = forces(
        x[0], x[2], x[3], x[4], u[1], x[11], x[5], x[7], x[9], x[6], x[8], x[10], q
    )
    return physics.output_vector(x, qbar, lift, drag, thrust, moment, 0.0)
