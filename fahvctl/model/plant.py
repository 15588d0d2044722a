"""The FAHV plant as a python-control :class:`~control.NonlinearIOSystem`.

The wrapper only adapts signatures: dynamics and outputs are the compiled functions of
:mod:`fahvctl.model.physics`. The parameter vector travels in a closure, never in python-control's
shared ``params`` namespace (docs/python-control.md s3).
"""

from __future__ import annotations

import control as ct
import numpy as np

from fahvctl.model import physics
from fahvctl.model.parameters import VehicleParameters, resolve_parameters

__all__ = ["plant_system", "resolve_parameters"]


def plant_system(
    params: VehicleParameters | str | None = None,
    *,
    design: bool = False,
    name: str = "fahv",
) -> ct.NonlinearIOSystem:
    """Build the FAHV plant as a named python-control nonlinear system.

    Parameters
    ----------
    params : VehicleParameters or str, optional
        Parameter set, built-in name or path. Default ``"flexible"``.
    design : bool, optional
        Use the design-model flags (no elastic terms in the forces, no elevator or canard in
        lift and drag), docs/model.md s4.1.
    name : str, optional
        System name.

    Returns
    -------
    control.NonlinearIOSystem
        States :data:`fahvctl.model.physics.STATE_NAMES`, inputs ``Phi_c``, ``delta_e`` and outputs
        :data:`fahvctl.model.physics.OUTPUT_NAMES`.

    Examples
    --------
    >>> sys = plant_system("parker2007-rigid")
    >>> sys.ninputs, sys.nstates, sys.noutputs
    (2, 13, 16)
    """
    p = resolve_parameters(params)
    if design:
        p = p.design_model()
    vec = p.vector

    def updfcn(t, x, u, _params):
        return physics.rhs(np.asarray(x, dtype=float), np.asarray(u, dtype=float), vec)

    def outfcn(t, x, u, _params):
        return physics.outputs(np.asarray(x, dtype=float), np.asarray(u, dtype=float), vec)

    sys = ct.nlsys(
        updfcn,
        outfcn,
        states=list(physics.STATE_NAMES),
        inputs=list(physics.INPUT_NAMES),
        outputs=list(physics.OUTPUT_NAMES),
        name=name,
    )
    # Provenance travels with the system (not in python-control's params namespace).
    sys.fahv_parameters = p
    return sys
