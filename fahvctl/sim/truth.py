"""Truth plants other than the curve fit: the first-principles model in the closed loop.

:func:`fahvctl.sim.engine.simulate` integrates the curve-fit physics
(:func:`fahvctl.model.physics.rhs_into`) unless it is given ``plant=``, a
:class:`TruthPlant`. A truth plant brings its own compiled loop: the engine's own loop code
(``_loop_py``, ``_after_update``, ``_rk4_plant_and_reference``), with the one global
``physics`` rebound to a module whose ``rhs_into(x, u, pp, out)`` has the same signature
(:mod:`fahvctl.model.fp.vehicle`). So the sampled-data loop, the actuator and fault block,
the divergence checks and the recording are the very same code; only the plant derivative
differs. The plant reads its data after the curve-fit set's vector (``pp = [p.vector,
plant.vector]``): the set still gives the input limits and the divergence limits.

The loop is compiled once per process and cached on disk (under its own name, with the
plant's sources in the freshness digest: :func:`fahvctl.jitcache.compile_fresh`).
"""

from __future__ import annotations

import dataclasses
import functools
import types as pytypes

import numpy as np
from numba import njit

from fahvctl.jitcache import compile_fresh

__all__ = ["PLANT_TRUTHS", "TruthPlant", "first_principles_plant", "resolve_truth"]

PLANT_TRUTHS = ("first-principles",)
"""The truths (:data:`fahvctl.model.truth.TRUTHS`) that are plants of their own."""


def _rebound(func, name, **globals_):
    """A copy of a numba function's Python code with some globals replaced."""
    py = getattr(func, "py_func", func)
    namespace = {**py.__globals__, **globals_}
    new = pytypes.FunctionType(py.__code__, namespace, name, py.__defaults__)
    new.__qualname__ = name
    return new


_CHAIN = ("_rk4_plant_and_reference", "_advance_sample", "_after_update")
"""The engine's compiled functions between the plant call and the loop, callee first."""


@functools.cache
def _loops(plant_module_name: str):
    """The engine's compiled loop and its Python-level variant with ``physics`` rebound."""
    import importlib

    from fahvctl.sim import engine

    plant_module = importlib.import_module(plant_module_name)
    tag = plant_module_name.rsplit(".", 1)[-1]
    # rebind the chain from the plant call up to the loop: each function gets the rebound
    # versions of the ones it calls (the names the engine defines, in calling order)
    rebound = {}
    for name in _CHAIN:
        func = getattr(engine, name, None)
        if func is None:
            continue
        extra = {"physics": plant_module} if name == _CHAIN[0] else {}
        rebound[name] = njit(cache=True, error_model="numpy", inline="always")(
            _rebound(func, f"{name}_{tag}", **rebound, **extra)
        )
    after = rebound["_after_update"]
    loop_py = _rebound(engine._loop_py, f"_loop_{tag}", **rebound)

    def compile_loop():
        return njit(engine._LOOP_SIGNATURE, cache=True, error_model="numpy", nogil=True)(loop_py)

    sources = [*engine._CACHE_DEPENDENCIES, __file__, plant_module.__file__]
    for dep in ("gasdyn", "scramjet", "geometry"):
        mod = importlib.import_module(f"fahvctl.model.fp.{dep}")
        sources.append(mod.__file__)
    compiled = compile_fresh(compile_loop, f"engine._loop_{tag}", sources)

    after.compile(engine._AFTER_UPDATE_SIGNATURE)
    step = after.overloads[engine._AFTER_UPDATE_SIGNATURE.args].entry_point
    python_loop = _rebound(
        engine._loop_py, f"_loop_{tag}_python", _after_update=step,
        borrow=lambda arr: arr, keep_alive=len,
    )  # fmt: skip
    return compiled, python_loop


@dataclasses.dataclass(frozen=True, kw_only=True)
class TruthPlant:
    """A plant for :func:`fahvctl.sim.engine.simulate` (``plant=``).

    Attributes
    ----------
    name : str
        ``"first-principles"``.
    module : str
        The module providing ``rhs_into(x, u, pp, out)``.
    vector : ndarray
        The plant's data, appended to the curve-fit set's vector.
    model : object
        The data object (:class:`~fahvctl.model.fp.geometry.FirstPrinciplesModel`).
    """

    name: str
    module: str
    vector: np.ndarray
    model: object

    def loop(self, compiled: bool):
        """The compiled loop (``compiled``) or the Python-level one, for this plant."""
        fast, slow = _loops(self.module)
        return fast if compiled else slow

    def provenance(self) -> dict:
        """JSON-ready description (the data's provenance)."""
        return {"truth": self.name, "module": self.module, "data": self.model.provenance()}

    def initial_state(self, velocity: float, altitude: float) -> np.ndarray:
        """The plant's own level-flight trim state at ``(velocity, altitude)``.

        Raises
        ------
        fahvctl.errors.ResultFailure
            When the plant has no trim there.
        """
        from fahvctl.errors import ResultFailure
        from fahvctl.model.fp.trim import trim_fp

        tp = trim_fp(self.model, velocity, altitude)
        if not tp.success:
            raise ResultFailure(f"first-principles truth: {tp.message}")
        return tp.states

    def __reduce__(self):
        return (_rebuild, (self.name, self.model))


def _rebuild(name, model):
    return first_principles_plant(model)


def first_principles_plant(model=None, *, engine_zeta=None, engine_omega=None) -> TruthPlant:
    """The first-principles model (:mod:`fahvctl.model.fp`) as a truth plant.

    Parameters
    ----------
    model : FirstPrinciplesModel, optional
        Default: the shipped ``fp-geometry`` data.
    engine_zeta, engine_omega : float, optional
        Fuel-system dynamics to use instead of the model's (pass the curve-fit set's
        ``zeta_n``, ``omega_n`` so both plants share the actuator dynamics).
    """
    from fahvctl.model.fp.geometry import load_model

    if model is None:
        model = load_model()
    changes = {}
    if engine_zeta is not None:
        changes["engine_zeta"] = float(engine_zeta)
    if engine_omega is not None:
        changes["engine_omega"] = float(engine_omega)
    if changes:
        model = dataclasses.replace(model, **changes)
    return TruthPlant(
        name="first-principles",
        module="fahvctl.model.fp.vehicle",
        vector=np.array(model.vector),
        model=model,
    )


def resolve_truth(name: str | None, params=None) -> TruthPlant | None:
    """The plant for a truth name: ``None`` (the parameter set's curve fit) or a
    :class:`TruthPlant`.

    Parameters
    ----------
    name : str or None
        A name of :data:`fahvctl.model.truth.TRUTHS` (``None``: the default). Only the names
        in :data:`PLANT_TRUTHS` give a plant; the others are curve-fit variants that
        :func:`fahvctl.model.truth.truth_parameters` resolves.
    params : VehicleParameters, optional
        The run's parameter set; its fuel-system dynamics are used by the truth plant.

    Raises
    ------
    fahvctl.errors.InputError
        For an unknown name.
    """
    from fahvctl.errors import InputError
    from fahvctl.model.truth import truth_names

    if name is None or (name in truth_names() and name not in PLANT_TRUTHS):
        return None
    if name == "first-principles":
        if params is None:
            return first_principles_plant()
        return first_principles_plant(engine_zeta=params["zeta_n"], engine_omega=params["omega_n"])
    raise InputError(f"--truth: unknown truth {name!r} (allowed: {', '.join(truth_names())})")
