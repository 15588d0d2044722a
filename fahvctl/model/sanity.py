"""Evaluate the compiled physics on a freshly loaded parameter set, before any work starts.

A coefficient can be finite and still make the physics overflow (``CL_a = 1e200``: the lift
is about 1e205 lbf/ft, and the trim's least squares squares it). :func:`physics_problem`
evaluates the state derivative and the outputs on a small grid around the file's own
reference condition: the corners of its ``[V_min, V_max]``, ``[h_min, h_max]``, alpha,
elevator and ``Phi`` limits, with unit modal deflections so that every coupling term counts.
Every value must be finite and below :data:`BOUND` in magnitude. When one is not, the key to
blame is found by resetting the suspicious coefficients, one at a time, to the built-in
``flexible`` values and evaluating again.
"""

from __future__ import annotations

import itertools

import numpy as np

from fahvctl.model import layout

__all__ = ["BOUND", "physics_problem"]

BOUND = 1e100
"""Largest magnitude accepted in a derivative or output at the check points (the solvers
square these values; 1e100 squared is still finite)."""


def _grid(vector: np.ndarray):
    p = dict(zip(layout.PARAMETER_NAMES, vector, strict=True))
    vs = (p["V_min"], 0.5 * (p["V_min"] + p["V_max"]), p["V_max"])
    h0 = min(max(p["h0"], p["h_min"]), p["h_max"])
    hs = (p["h_min"], h0, p["h_max"])
    alphas = (p["alpha_min"], p["alpha_max"])
    elevators = (p["delta_e_min"], p["delta_e_max"])
    phis = (p["Phi_min"], p["Phi_max"])
    for V, h, alpha, de, phi in itertools.product(vs, hs, alphas, elevators, phis):
        x = np.array([V, 0.0, h, alpha, 0.1, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, phi, 0.0])
        yield x, np.array([phi, de])


def _worst(vector: np.ndarray) -> float:
    """Largest magnitude over the grid (inf when anything is not finite)."""
    from fahvctl.model import physics

    worst = 0.0
    with np.errstate(all="ignore"):
        for x, u in _grid(vector):
            values = np.concatenate([physics.rhs(x, u, vector), physics.outputs(x, u, vector)])
            if not np.all(np.isfinite(values)):
                return np.inf
            worst = max(worst, float(np.max(np.abs(values))))
    return worst


def physics_problem(params, reference=None) -> tuple[str, str] | None:
    """``None`` when the physics stays finite and bounded, else ``(key, problem)``.

    Parameters
    ----------
    params : VehicleParameters
        The set to check.
    reference : VehicleParameters, optional
        Values to reset suspicious coefficients to (default: the built-in ``flexible``).

    Returns
    -------
    tuple of str or None
        The coefficient to blame (``"section.name"``) and a one-line description.
    """
    vector = np.array(params.vector, dtype=float)
    worst = _worst(vector)
    if worst < BOUND:
        return None
    if reference is None:
        from fahvctl.model.parameters import load_parameters

        reference = load_parameters("flexible", check_physics=False)
    ref = reference.vector
    names = layout.PARAMETER_NAMES[: -len(layout.FLAGS)]
    # most deviated from the reference first
    order = sorted(
        range(len(names)),
        key=lambda i: -abs(vector[i] - ref[i]) / max(abs(ref[i]), 1.0),
    )
    what = "non-finite" if not np.isfinite(worst) else f"{worst:.3g} in magnitude"
    for i in order:
        if vector[i] == ref[i]:
            continue
        trial = vector.copy()
        trial[i] = ref[i]
        if _worst(trial) < BOUND:
            name = names[i]
            section = next(s for s, ks in layout.SECTIONS.items() if name in ks)
            return (
                f"{section}.{name}.value",
                f"value {vector[i]:g} makes the physics overflow (forces or derivatives "
                f"{what} within the file's own V, h, alpha, elevator and Phi limits)",
            )
    return (
        "",
        f"the coefficients make the physics overflow (forces or derivatives {what} within the "
        "file's own limits); no single coefficient is to blame",
    )
