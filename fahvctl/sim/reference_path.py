"""The same closed loop in python-control: the oracle for :func:`fahvctl.sim.engine.simulate`.

The blocks are python-control systems built from the same compiled functions as the fast
engine, joined by :func:`control.interconnect` *by signal name*:

- ``plant``: :func:`fahvctl.model.physics.rhs` with the full state as output (the controller
  measures all 13 states; :func:`fahvctl.model.plant.plant_system` outputs physical quantities);
- ``reference``: :func:`~fahvctl.sim.references.reference_system`, outputs ``V_d`` ...
  ``h_d_ddddot``;
- ``controller``: :func:`fahvctl.sim.controllers.controller_system`, in continuous time;
- ``actuator``: :func:`fahvctl.sim.actuators.actuator_system`, saturation and static faults.

The loop is run by :func:`control.input_output_response` (scipy ``solve_ivp``). Its controller
is continuous, so the fast engine's forward-Euler/ZOH implementation differs from it by O(T).
"""

from __future__ import annotations

import math
import time as _time

import control as ct
import numpy as np

from fahvctl import provenance as _prov
from fahvctl.model import physics
from fahvctl.model.parameters import VehicleParameters, resolve_parameters
from fahvctl.sim.actuators import Actuator, actuator_system, healthy_actuator
from fahvctl.sim.controllers import Controller, controller_system
from fahvctl.sim.references import Reference, reference_system
from fahvctl.sim.results import SimulationResult

__all__ = ["state_plant_system", "closed_loop_system", "reference_response"]


def state_plant_system(
    params: VehicleParameters | str | None = None, *, name: str = "plant"
) -> ct.NonlinearIOSystem:
    """The FAHV plant with its full state as outputs (same compiled physics).

    Parameters
    ----------
    params : VehicleParameters or str, optional
        Parameter set (default ``"flexible"``).
    name : str, optional
        System name.

    Returns
    -------
    control.NonlinearIOSystem
        Inputs ``Phi_c``, ``delta_e``; states and outputs
        :data:`fahvctl.model.physics.STATE_NAMES`.
    """
    vec = np.array(resolve_parameters(params).vector)

    def updfcn(t, x, u, _params):
        return physics.rhs(np.array(x, dtype=float), np.array(u, dtype=float), vec)

    return ct.nlsys(
        updfcn,
        None,
        states=list(physics.STATE_NAMES),
        inputs=list(physics.INPUT_NAMES),
        outputs=list(physics.STATE_NAMES),
        name=name,
    )


def closed_loop_system(
    plant_params: VehicleParameters | str | None,
    controller: Controller,
    reference: Reference,
    *,
    actuator: Actuator | None = None,
) -> ct.InterconnectedSystem:
    """Interconnect plant, reference, controller and actuator by signal name.

    Parameters
    ----------
    plant_params : VehicleParameters or str or None
        Parameter set.
    controller : Controller
        Run in continuous time (the ``dx`` of its update integrated by the ODE solver).
    reference : Reference
        Reference generator.
    actuator : Actuator, optional
        Default: saturation at the parameter set's limits. Rate limits and stuck faults
        are refused (they need the sampled engine's memory).

    Returns
    -------
    control.InterconnectedSystem
        No inputs. Outputs: the 13 plant states, ``Phi_c_cmd``, ``delta_e_cmd``, the applied
        ``Phi_c``, ``delta_e``, the references and the controller diagnostics. States in the
        order plant, reference, controller.
    """
    p = resolve_parameters(plant_params)
    if actuator is None:
        actuator = healthy_actuator(p)
    blocks = [
        state_plant_system(p, name="plant"),
        reference_system(reference, name="reference"),
        controller_system(controller, name="controller"),
        actuator_system(actuator, name="actuator"),
    ]
    outputs = (
        list(physics.STATE_NAMES)
        + list(controller.output_names[:2])
        + list(physics.INPUT_NAMES)
        + list(blocks[1].output_labels)
        + list(controller.diagnostic_names)
    )
    return ct.interconnect(blocks, inputs=[], outputs=outputs, name="closed_loop")


def reference_response(
    plant_params: VehicleParameters | str | None,
    controller: Controller,
    reference: Reference,
    *,
    x0,
    t_final: float,
    actuator: Actuator | None = None,
    output_interval: float = 0.01,
    method: str = "RK45",
    rtol: float = 1e-8,
    atol: float = 1e-8,
    max_step: float = math.inf,
) -> SimulationResult:
    """Run the python-control closed loop and package it like the fast engine's result.

    Parameters
    ----------
    plant_params : VehicleParameters or str or None
        Parameter set.
    controller : Controller
        Controller (continuous-time here).
    reference : Reference
        Reference generator.
    x0 : array_like, shape (13,) or TrimPoint
        Initial plant state.
    t_final : float
        Final time [s].
    actuator : Actuator, optional
        See :func:`closed_loop_system`.
    output_interval : float, optional
        Spacing of the returned samples [s].
    method : str, optional
        ``solve_ivp`` method (``"RK45"``, ``"Radau"``, ...).
    rtol, atol, max_step : float, optional
        ``solve_ivp`` tolerances and maximum step [s].

    Returns
    -------
    SimulationResult
        Same names as :func:`fahvctl.sim.engine.simulate`; ``inputs_commanded`` and
        ``inputs_applied`` are the continuous signals at the output times.
    """
    p = resolve_parameters(plant_params)
    sys = closed_loop_system(p, controller, reference, actuator=actuator)
    x0 = np.array(getattr(x0, "states", x0), dtype=float).reshape(-1)
    X0 = np.concatenate([x0, reference.w0, controller.z0])
    n = int(round(t_final / output_interval))
    timepts = np.linspace(0.0, n * output_interval, n + 1)
    started = _time.perf_counter()
    resp = ct.input_output_response(
        sys,
        timepts,
        0.0,
        X0,
        solve_ivp_method=method,
        solve_ivp_kwargs={"rtol": rtol, "atol": atol, "max_step": max_step},
        ignore_errors=True,
    )
    wall = _time.perf_counter() - started
    y = np.asarray(resp.y).T
    xs = np.asarray(resp.x).T
    ns = physics.N_STATES
    nw = reference.w0.size
    nd = len(controller.diagnostic_names)
    time = np.asarray(resp.t)
    return SimulationResult(
        time=time,
        states=y[:, :ns],
        inputs_commanded=y[:, ns : ns + 2],
        inputs_applied=y[:, ns + 2 : ns + 4],
        references=y[:, ns + 4 : ns + 13],
        diagnostics=y[:, ns + 13 : ns + 13 + nd],
        controller_states=xs[:, ns + nw :],
        reference_states=xs[:, ns : ns + nw],
        controller_state_names=controller.state_names,
        diagnostic_names=controller.diagnostic_names,
        reference_state_names=reference.state_names,
        success=bool(resp.success),
        status=0 if resp.success else 8,
        message=f"solve_ivp {method}: " + str(resp.message or "completed"),
        provenance={
            **_prov.provenance(),
            "engine": f"control.input_output_response, solve_ivp {method}",
            "rtol": rtol,
            "atol": atol,
            "max_step": None if math.isinf(max_step) else max_step,
            "parameters": p.provenance(),
            "controller": {"name": controller.name, **dict(controller.provenance)},
            "reference": {"name": reference.name, **dict(reference.provenance)},
            "wall_time_s": wall,
        },
    )
