"""Named indices and codes shared by the engine, the blocks and compiled controllers.

Module-level integers, which numba folds as compile-time constants: the reference vector
``r``, the controller's command outputs, the engine's status codes and the actuator's fault
kinds. Plant state indices are :mod:`fahvctl.model.signals`.
"""

from types import MappingProxyType

__all__ = [
    "REFERENCE_NAMES",
    "R_V_D",
    "R_V_D_DOT",
    "R_V_D_DDOT",
    "R_V_D_DDDOT",
    "R_H_D",
    "R_H_D_DOT",
    "R_H_D_DDOT",
    "R_H_D_DDDOT",
    "R_H_D_DDDDOT",
    "N_REFERENCES",
    "COMMAND_NAMES",
    "OUT_PHI_C_CMD",
    "OUT_DELTA_E_CMD",
    "N_COMMANDS",
    "STATUS_OK",
    "STATUS_STATE_NOT_FINITE",
    "STATUS_ALPHA_RANGE",
    "STATUS_V_RANGE",
    "STATUS_H_RANGE",
    "STATUS_CONTROLLER_NOT_FINITE",
    "STATUS_REFERENCE_NOT_FINITE",
    "STATUS_SOLVER_FAILED",
    "STATUS_RAISED",
    "STATUS_MESSAGES",
    "FAULT_KINDS",
    "FAULT_NONE",
    "FAULT_LOSS_OF_EFFECTIVENESS",
    "FAULT_STUCK",
    "FAULT_FLOAT",
    "FAULT_BIAS",
    "FAULT_RAMP",
]

REFERENCE_NAMES = (
    "V_d",
    "V_d_dot",
    "V_d_ddot",
    "V_d_dddot",
    "h_d",
    "h_d_dot",
    "h_d_ddot",
    "h_d_dddot",
    "h_d_ddddot",
)
"""Reference vector ``r``: desired airspeed [ft/s] and its first three time derivatives
[ft/s^2, ft/s^3, ft/s^4], desired altitude [ft] and its first four time derivatives."""

R_V_D = 0
R_V_D_DOT = 1
R_V_D_DDOT = 2
R_V_D_DDDOT = 3
R_H_D = 4
R_H_D_DOT = 5
R_H_D_DDOT = 6
R_H_D_DDDOT = 7
R_H_D_DDDDOT = 8
N_REFERENCES = 9

COMMAND_NAMES = ("Phi_c_cmd", "delta_e_cmd")
"""The first two entries of every controller output: commanded fuel-equivalence ratio [-] and
commanded elevator [rad], before the actuator and fault block."""

OUT_PHI_C_CMD = 0
OUT_DELTA_E_CMD = 1
N_COMMANDS = 2

# --- engine status codes --------------------------------------------------------------------
STATUS_OK = 0
STATUS_STATE_NOT_FINITE = 1
STATUS_ALPHA_RANGE = 2
STATUS_V_RANGE = 3
STATUS_H_RANGE = 4
STATUS_CONTROLLER_NOT_FINITE = 5
STATUS_REFERENCE_NOT_FINITE = 6
# 7 was "controller output has the wrong length"; the engine now owns the output buffer.
STATUS_SOLVER_FAILED = 8
STATUS_RAISED = -1

STATUS_MESSAGES = MappingProxyType(
    {
        STATUS_OK: "completed",
        STATUS_STATE_NOT_FINITE: "plant state not finite",
        STATUS_ALPHA_RANGE: "angle of attack outside the fits' range",
        STATUS_V_RANGE: "airspeed outside the fits' range",
        STATUS_H_RANGE: "altitude outside the fits' range",
        STATUS_CONTROLLER_NOT_FINITE: "controller state or output not finite",
        STATUS_REFERENCE_NOT_FINITE: "reference not finite",
        STATUS_SOLVER_FAILED: "the ODE solver failed (python-control reference path)",
        STATUS_RAISED: "the run raised an exception",
    }
)
"""Status codes of :attr:`fahvctl.sim.results.SimulationResult.status` (0 is success)."""

# --- actuator fault kinds -------------------------------------------------------------------
FAULT_KINDS = ("none", "loss_of_effectiveness", "stuck", "float", "bias", "ramp")
"""Fault kinds, in the order of their integer codes in the compiled actuator table."""

FAULT_NONE = 0
FAULT_LOSS_OF_EFFECTIVENESS = 1
FAULT_STUCK = 2
FAULT_FLOAT = 3
FAULT_BIAS = 4
FAULT_RAMP = 5
