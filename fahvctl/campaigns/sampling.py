"""Seeded sampling: run ``i``'s inputs from the spec, its seed and ``i`` alone.

Each dispersion is one coordinate of the unit hypercube; sample ``j``'s point ``u_j`` maps to
values through each distribution's ``ppf`` (:meth:`fahvctl.campaigns.spec.Dispersion.draw`).

- ``sobol``: the scrambled Sobol sequence of :class:`scipy.stats.qmc.Sobol` seeded with the
  campaign seed; point ``j`` is the ``j``-th of the sequence (drawn as the first power of two
  at least ``runs`` long, so the balance properties hold and point ``j`` does not depend on
  ``runs``).
- ``lhs``: :class:`scipy.stats.qmc.LatinHypercube` with ``runs`` strata, seeded likewise
  (a Latin hypercube is defined by its size: point ``j`` depends on ``runs``, not on which
  runs are done).
- ``random``: point ``j`` is drawn by its own generator,
  ``numpy.random.default_rng(SeedSequence([seed, j]))``.
- ``saltelli``: SALib's Saltelli design without second-order terms (``runs = N (D + 2)``,
  blocks ``A, AB_1, ..., AB_D, B`` from a scrambled Sobol sequence seeded likewise), the only
  layout from which the campaign report computes Sobol indices
  (:mod:`fahvctl.campaigns.sensitivity`).

The design matrix is computed once per spec (cached), so which runs are done, in what order,
by which process, never changes a run's inputs. Each run also gets its own integer seed
(:func:`run_seed`) for anything random inside a run (the noise of the scenario's sensors).
"""

from __future__ import annotations

import math
from functools import lru_cache

import numpy as np

__all__ = ["design_matrix", "run_inputs", "run_seed", "unit_point"]

_SALT = 0x46414856  # "FAHV": separates the run seeds from the sampling streams


@lru_cache(maxsize=8)
def _matrix(sampling: str, dimension: int, runs: int, seed: int) -> np.ndarray:
    from scipy.stats import qmc

    if dimension == 0:
        return np.empty((runs, 0))
    if sampling == "sobol":
        m = max(0, math.ceil(math.log2(runs)))
        u = qmc.Sobol(dimension, scramble=True, seed=np.random.default_rng(seed)).random_base2(m)
        u = u[:runs]
    elif sampling == "lhs":
        u = qmc.LatinHypercube(dimension, seed=np.random.default_rng(seed)).random(runs)
    elif sampling == "random":
        u = np.array(
            [np.random.default_rng(np.random.SeedSequence([seed, j])).random(dimension)
             for j in range(runs)]
        )  # fmt: skip
    elif sampling == "saltelli":
        from SALib.sample import sobol as saltelli

        problem = {
            "num_vars": dimension,
            "names": [f"u{k}" for k in range(dimension)],
            "bounds": [[0.0, 1.0]] * dimension,
        }
        n = runs // (dimension + 2)
        u = saltelli.sample(problem, n, calc_second_order=False, scramble=True, seed=seed)
    else:
        raise ValueError(f"unknown sampling {sampling!r}")
    # keep every coordinate strictly inside (0, 1): ppf(0) and ppf(1) are the (possibly
    # infinite) ends of the support
    u = np.clip(u, 1e-12, 1.0 - 1e-12)
    u.setflags(write=False)
    return u


def design_matrix(spec) -> np.ndarray:
    """The ``(runs, dimension)`` unit-hypercube points of a spec (read-only, cached)."""
    return _matrix(spec.sampling, spec.dimension, spec.runs, spec.seed)


def unit_point(spec, sample: int) -> np.ndarray:
    """Sample ``sample``'s point of the unit hypercube."""
    return design_matrix(spec)[sample]


def run_seed(spec, run_id: int) -> int:
    """The run's own seed: a 53-bit integer from ``SeedSequence([seed, salt, run_id])`` (the
    range a sensor block's noise seed takes, :class:`fahvctl.sim.sensors.Sensors`)."""
    state = np.random.SeedSequence([spec.seed, _SALT, int(run_id)]).generate_state(2, np.uint32)
    return ((int(state[0]) << 32) | int(state[1])) & ((1 << 53) - 1)


def run_inputs(spec, run_id: int) -> tuple[dict, dict]:
    """``(inputs, condition)`` of a run.

    Returns
    -------
    inputs : dict
        Every dispersed input's value by name (the index of the chosen value for a ``choice``),
        plus ``V_ft_s`` and ``h_ft``, the flight condition [ft/s, ft].
    condition : dict
        ``controller``, ``condition_index``, ``sample``, ``V_ft_s``, ``h_ft`` and, for each
        ``choice`` dispersion, ``choice.<name>``: the chosen value itself.
    """
    controller, cond_index, sample = spec.cell(run_id)
    u = unit_point(spec, sample)
    velocity, altitude = spec.conditions[cond_index]
    inputs: dict = {}
    condition: dict = {"controller": controller, "condition_index": cond_index, "sample": sample}
    for k, disp in enumerate(spec.dispersions):
        x = disp.draw(float(u[k]))
        if disp.target == "condition":
            if disp.field == "V_ft_s":
                velocity = x
            else:
                altitude = x
            continue
        inputs[disp.name] = x
        if disp.choices:
            condition[f"choice.{disp.name}"] = disp.choices[int(x)]
    inputs["V_ft_s"] = float(velocity)
    inputs["h_ft"] = float(altitude)
    condition["V_ft_s"] = float(velocity)
    condition["h_ft"] = float(altitude)
    return inputs, condition
