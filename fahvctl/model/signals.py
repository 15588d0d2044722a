"""Named indices into the plant's state and input vectors.

Compiled code indexes ``x`` and ``u`` with these module-level integers instead of bare numbers;
numba reads module globals as compile-time constants, so they cost nothing. The order is the
one of :data:`fahvctl.model.physics.STATE_NAMES` and :data:`~fahvctl.model.physics.INPUT_NAMES`,
and a test checks that each constant names the entry it indexes.
"""

__all__ = [
    "X_V",
    "X_GAMMA",
    "X_H",
    "X_ALPHA",
    "X_Q",
    "X_ETA1",
    "X_ETA1_DOT",
    "X_ETA2",
    "X_ETA2_DOT",
    "X_ETA3",
    "X_ETA3_DOT",
    "X_PHI",
    "X_PHI_DOT",
    "U_PHI_C",
    "U_DELTA_E",
]

X_V = 0
"""Airspeed V [ft/s]."""
X_GAMMA = 1
"""Flight-path angle gamma [rad]."""
X_H = 2
"""Altitude h [ft]."""
X_ALPHA = 3
"""Angle of attack alpha [rad]."""
X_Q = 4
"""Pitch rate Q [rad/s]."""
X_ETA1 = 5
"""First elastic mode coordinate eta1 (mass-normalized; units in docs/model.md)."""
X_ETA1_DOT = 6
"""Its rate (eta1's unit per s)."""
X_ETA2 = 7
"""Second elastic mode amplitude eta2."""
X_ETA2_DOT = 8
"""Its rate."""
X_ETA3 = 9
"""Third elastic mode amplitude eta3."""
X_ETA3_DOT = 10
"""Its rate."""
X_PHI = 11
"""Fuel-equivalence ratio Phi (engine state) [-]."""
X_PHI_DOT = 12
"""Its rate [1/s]."""

U_PHI_C = 0
"""Commanded fuel-equivalence ratio Phi_c [-] (plant input)."""
U_DELTA_E = 1
"""Elevator deflection delta_e [rad] (plant input)."""

# --- the design model's input-output chain (fahvctl.model.iolin.io_chain_into) -------------
C_V_DOT = 0
"""V' [ft/s^2]."""
C_V_DDOT = 1
"""V'' [ft/s^3]."""
C_H_DOT = 2
"""h' [ft/s]."""
C_H_DDOT = 3
"""h'' [ft/s^2]."""
C_H_DDDOT = 4
"""h''' [ft/s^3]."""
C_F_V = 5
"""f_V, the drift of V''' [ft/s^4]."""
C_F_H = 6
"""f_h, the drift of h'''' [ft/s^5]."""
C_B11 = 7
"""B[0, 0] = dV'''/dPhi_c [ft/s^4]."""
C_B12 = 8
"""B[0, 1] = dV'''/ddelta_e [ft/s^4/rad]."""
C_B21 = 9
"""B[1, 0] = dh''''/dPhi_c [ft/s^5]."""
C_B22 = 10
"""B[1, 1] = dh''''/ddelta_e [ft/s^5/rad]."""
N_CHAIN = 11
"""Length of the chain vector."""
