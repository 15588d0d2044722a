"""The first-principles plant as a python-control :class:`~control.NonlinearIOSystem`.

Same states, inputs and outputs as :func:`fahvctl.model.plant.plant_system`, so either can
stand in an interconnection. The data vector travels in a closure (docs/python-control.md
s3).
"""

from __future__ import annotations

import control as ct
import numpy as np

from fahvctl.model import physics
from fahvctl.model.fp import vehicle
from fahvctl.model.fp.geometry import FirstPrinciplesModel, load_model

__all__ = ["fp_plant_system"]


def fp_plant_system(
    model: FirstPrinciplesModel | None = None, *, name: str = "fahv_fp"
) -> ct.NonlinearIOSystem:
    """Build the first-principles plant as a named python-control nonlinear system.

    Parameters
    ----------
    model : FirstPrinciplesModel, optional
        Default: the shipped ``fp-geometry`` data.
    name : str, optional
        System name.

    Returns
    -------
    control.NonlinearIOSystem
        States :data:`fahvctl.model.physics.STATE_NAMES`, inputs ``Phi_c``, ``delta_e``,
        outputs :data:`fahvctl.model.physics.OUTPUT_NAMES` (the canard output is zero).

    Examples
    --------
    >>> sys = fp_plant_system()
    >>> sys.ninputs, sys.nstates, sys.noutputs
    (2, 13, 16)
    """
    model = load_model() if model is None else model
    vec = model.vector

    def updfcn(t, x, u, _params):
        return vehicle.rhs(np.asarray(x, dtype=float), np.asarray(u, dtype=float), vec)

    def outfcn(t, x, u, _params):
        return vehicle.outputs(np.asarray(x, dtype=float), np.asarray(u, dtype=float), vec)

    sys = ct.nlsys(
        updfcn,
        outfcn,
        states=list(physics.STATE_NAMES),
        inputs=list(physics.INPUT_NAMES),
        outputs=list(physics.OUTPUT_NAMES),
        name=name,
    )
    sys.fahv_first_principles = model
    return sys
