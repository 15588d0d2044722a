"""A one-dimensional scramjet: inlet capture, diffuser, Rayleigh combustor, nozzle.

Compiled scalar functions (see :mod:`fahvctl.model.fp.gasdyn` for why no library). The
bookkeeping is docs/first-principles.md s3: the engine's thrust is the change of stream
thrust between the inlet station (the post-shock state behind the forebody ramp) and the
internal nozzle exit, along the body axis, with ambient pressure subtracted.
"""

from math import cos, sin, sqrt

from numba import njit

from fahvctl.model.fp import gasdyn

__all__ = ["capture_height", "engine"]

_JIT_INLINE = {"cache": True, "error_model": "numpy", "inline": "always"}


@njit(**_JIT_INLINE)
def capture_height(alpha, beta, ramp_angle, forebody_length, lip_depth):
    """Free-stream height [ft] of the tube the inlet captures (per unit span).

    The nose sits at the origin, the cowl lip at ``(forebody_length, -lip_depth)`` in body
    axes (x aft, z up), the ramp shock leaves the nose at ``beta`` to the free stream, which
    is inclined at ``alpha``. When the shock passes ahead of the lip, the captured tube is the
    one whose post-shock streamline (parallel to the ramp) ends at the lip: trace it back
    from the lip along the ramp to the shock, then upstream along the free stream. Otherwise
    every streamline down to the lip's is captured. Both give ``s sin(beta)``, with ``s`` the
    distance from the nose to where the bounding streamline meets the shock, so the height is
    continuous at shock-on-lip.

    Parameters
    ----------
    alpha : float
        Angle of attack [rad].
    beta : float
        Ramp shock angle to the free stream [rad].
    ramp_angle : float
        Ramp angle below the body axis [rad].
    forebody_length : float
        Nose to cowl-lip station [ft].
    lip_depth : float
        Lip below the nose [ft].

    Returns
    -------
    tuple of (float, bool)
        ``(height, spilling)``.
    """
    shock_dir = beta - alpha  # shock line angle below the body axis
    lip_angle = lip_depth / forebody_length  # tan of the lip's angle below the nose
    if sin(shock_dir) / cos(shock_dir) <= lip_angle:
        # shock on or behind the lip: capture everything above the lip streamline
        return forebody_length * sin(alpha) + lip_depth * cos(alpha), False
    # s (cos d, -sin d) = (L1, -zl) + t (-cos r, sin r), solved for s (Cramer's rule)
    cd = cos(shock_dir)
    sd = sin(shock_dir)
    cr = cos(ramp_angle)
    sr = sin(ramp_angle)
    det = -cd * sr + sd * cr  # = sin(d - r)
    s = (-forebody_length * sr + lip_depth * cr) / det
    return s * sin(beta), True


@njit(**_JIT_INLINE)
def engine(
    M1,
    p1,
    T1,
    inflow_angle,
    mass_flow,
    Phi,
    diffuser_area_ratio,
    nozzle_area_ratio,
    combustion_efficiency,
    stoichiometric_fuel_air,
    heating_value,
    p_inf,
    g,
    R,
):
    """Thrust of the one-dimensional engine per unit span.

    Parameters
    ----------
    M1, p1, T1 : float
        Inlet-station state: Mach number, pressure [lbf/ft^2], temperature [degR].
    inflow_angle : float
        Angle of the inlet-station flow to the engine axis [rad] (its momentum enters along
        the axis with its cosine).
    mass_flow : float
        Captured air mass flow [slug/s per ft].
    Phi : float
        Fuel-equivalence ratio [-].
    diffuser_area_ratio, nozzle_area_ratio : float
        Combustor / inlet and nozzle-exit / inlet area ratios [-].
    combustion_efficiency : float
        Fraction of the fuel's heating value released [-].
    stoichiometric_fuel_air : float
        Stoichiometric fuel/air mass ratio [-].
    heating_value : float
        Fuel heating value [ft lbf/slug].
    p_inf : float
        Ambient pressure [lbf/ft^2].
    g, R : float
        Ratio of specific heats; gas constant [ft lbf/(slug degR)].

    Returns
    -------
    tuple
        ``(thrust, M_exit, p_exit, T_exit, M_combustor_exit, choked)``: thrust along the
        body axis [lbf/ft], the nozzle-exit state and whether the heat release was capped at
        thermal choking.
    """
    gm = 0.5 * (g - 1.0)
    ex = g / (g - 1.0)
    u1 = M1 * sqrt(g * R * T1)
    rho1 = p1 / (R * T1)
    A1 = mass_flow / (rho1 * u1)  # the captured tube's area at the inlet station
    T0 = T1 * (1.0 + gm * M1 * M1)
    p0 = p1 * (T0 / T1) ** ex
    # diffuser: isentropic area change
    M2 = gasdyn.supersonic_mach_from_area_ratio(
        gasdyn.area_ratio(M1, g) * diffuser_area_ratio, g, M1
    )
    p2 = p0 / (1.0 + gm * M2 * M2) ** ex
    # combustor: constant-area heat addition (Rayleigh), supersonic branch
    f = Phi * stoichiometric_fuel_air
    cp = g * R / (g - 1.0)
    tau = 1.0 + combustion_efficiency * f * heating_value / (cp * T0)
    M3, choked = gasdyn.rayleigh_supersonic_mach(M2, tau, g)
    if choked:
        tau = 1.0 / gasdyn.rayleigh_total_temperature_ratio(M2, g)
    p3 = p2 * (1.0 + g * M2 * M2) / (1.0 + g * M3 * M3)
    T03 = T0 * tau
    p03 = p3 * (1.0 + gm * M3 * M3) ** ex
    # nozzle: isentropic expansion to the exit area
    A3 = A1 * diffuser_area_ratio
    Ae = A1 * nozzle_area_ratio
    Me = gasdyn.supersonic_mach_from_area_ratio(
        gasdyn.area_ratio(M3, g) * Ae / A3, g, 1.0 + 2.0 * Ae / A3
    )
    pe = p03 / (1.0 + gm * Me * Me) ** ex
    Te = T03 / (1.0 + gm * Me * Me)
    ue = Me * sqrt(g * R * Te)
    thrust = (
        mass_flow * (1.0 + f) * ue
        + (pe - p_inf) * Ae
        - mass_flow * u1 * cos(inflow_angle)
        - (p1 - p_inf) * A1
    )
    return thrust, Me, pe, Te, M3, choked
