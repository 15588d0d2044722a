"""Layout of the flat parameter vector that the compiled physics reads.

Generated once from the section lists below and kept by hand since; the order is part of
the compiled cache key, so change it only together with every user of the indices.
``tests/test_parameters.py`` checks that the constants match ``PARAMETER_NAMES``.
"""

from types import MappingProxyType

SECTIONS = MappingProxyType(
    {
        "rigid": (
            "mass",
            "inertia_yy",
            "reference_area",
            "mean_chord",
            "thrust_moment_arm",
            "rho0",
            "h0",
            "scale_height",
            "gravity",
            "CL_a",
            "CL_de",
            "CL_0",
            "CD_a2",
            "CD_a",
            "CD_de2",
            "CD_de",
            "CD_0",
            "CM_a2",
            "CM_a",
            "CM_0",
            "c_e",
            "b1",
            "b2",
            "b3",
            "b4",
            "b5",
            "b6",
            "b7",
            "b8",
        ),
        "engine": (
            "zeta_n",
            "omega_n",
        ),
        "structure": (
            "zeta_m",
            "omega_1",
            "omega_2",
            "omega_3",
        ),
        "canard": (
            "CL_dc",
            "CD_dc2",
            "CD_dc",
            "CM_dc",
            "k_ec",
        ),
        "coupling": (
            "CT_eta1",
            "CT_eta2",
            "CT_eta3",
            "CL_eta1",
            "CL_eta2",
            "CL_eta3",
            "CD_eta1",
            "CD_eta2",
            "CD_eta3",
            "CM_eta1",
            "CM_eta2",
            "CM_eta3",
            "N1_a2",
            "N1_a",
            "N1_de",
            "N1_dc",
            "N1_0",
            "N1_eta1",
            "N1_eta2",
            "N1_eta3",
            "N2_a2",
            "N2_a",
            "N2_de",
            "N2_dc",
            "N2_0",
            "N2_eta1",
            "N2_eta2",
            "N2_eta3",
            "N3_a2",
            "N3_a",
            "N3_de",
            "N3_dc",
            "N3_0",
            "N3_eta1",
            "N3_eta2",
            "N3_eta3",
        ),
        "limits": (
            "Phi_min",
            "Phi_max",
            "delta_e_min",
            "delta_e_max",
            "alpha_min",
            "alpha_max",
            "V_min",
            "V_max",
            "h_min",
            "h_max",
        ),
    }
)
"""Coefficient names of each TOML section, in vector order."""

OPTIONAL_SECTIONS = frozenset({"canard", "coupling"})
"""Sections that may be absent from a file; their coefficients are then zero."""

FLAGS = ("flag_flex_forces", "flag_elevator_lift_drag")
"""Model-variant flags (1.0 = full model, 0.0 = design model); not read from files."""

PARAMETER_NAMES = tuple(n for names in SECTIONS.values() for n in names) + FLAGS
N_PARAMETERS = len(PARAMETER_NAMES)

MASS = 0
INERTIA_YY = 1
REFERENCE_AREA = 2
MEAN_CHORD = 3
THRUST_MOMENT_ARM = 4
RHO0 = 5
H0 = 6
SCALE_HEIGHT = 7
GRAVITY = 8
CL_A = 9
CL_DE = 10
CL_0 = 11
CD_A2 = 12
CD_A = 13
CD_DE2 = 14
CD_DE = 15
CD_0 = 16
CM_A2 = 17
CM_A = 18
CM_0 = 19
C_E = 20
B1 = 21
B2 = 22
B3 = 23
B4 = 24
B5 = 25
B6 = 26
B7 = 27
B8 = 28
ZETA_N = 29
OMEGA_N = 30
ZETA_M = 31
OMEGA_1 = 32
OMEGA_2 = 33
OMEGA_3 = 34
CL_DC = 35
CD_DC2 = 36
CD_DC = 37
CM_DC = 38
K_EC = 39
CT_ETA1 = 40
CT_ETA2 = 41
CT_ETA3 = 42
CL_ETA1 = 43
CL_ETA2 = 44
CL_ETA3 = 45
CD_ETA1 = 46
CD_ETA2 = 47
CD_ETA3 = 48
CM_ETA1 = 49
CM_ETA2 = 50
CM_ETA3 = 51
N1_A2 = 52
N1_A = 53
N1_DE = 54
N1_DC = 55
N1_0 = 56
N1_ETA1 = 57
N1_ETA2 = 58
N1_ETA3 = 59
N2_A2 = 60
N2_A = 61
N2_DE = 62
N2_DC = 63
N2_0 = 64
N2_ETA1 = 65
N2_ETA2 = 66
N2_ETA3 = 67
N3_A2 = 68
N3_A = 69
N3_DE = 70
N3_DC = 71
N3_0 = 72
N3_ETA1 = 73
N3_ETA2 = 74
N3_ETA3 = 75
PHI_MIN = 76
PHI_MAX = 77
DELTA_E_MIN = 78
DELTA_E_MAX = 79
ALPHA_MIN = 80
ALPHA_MAX = 81
V_MIN = 82
V_MAX = 83
H_MIN = 84
H_MAX = 85
FLAG_FLEX_FORCES = 86
FLAG_ELEVATOR_LIFT_DRAG = 87
