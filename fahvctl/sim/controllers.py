"""The controller contract shared by the fast engine and the python-control path.

A controller is two compiled functions with one fixed signature, plus its flat parameter
vector and its initial state::

    deriv(t, z, y, r, p)  -> dz/dt                       (continuous-time state derivative)
    output(t, z, y, r, p) -> [Phi_c_cmd, delta_e_cmd, diag_0, diag_1, ...]

with ``t`` the time [s], ``z`` the controller state, ``y`` the measured plant state (13
entries, :data:`fahvctl.model.physics.STATE_NAMES` order and units), ``r`` the reference vector
(:data:`REFERENCE_NAMES`, 9 entries) and ``p`` the controller's parameter vector; every array
is a contiguous ``float64`` vector. :func:`fahvctl.sim.engine.simulate` evaluates them at each
sample (the state is advanced by forward Euler, the digital implementation) and
:func:`controller_system` wraps the very same functions as a continuous
:class:`control.NonlinearIOSystem`.

Writing a controller: define plain python functions with that signature (numba-compatible
code, no closures over mutable values; read everything from ``p``) in a module file, pass them
through :func:`controller_function`, and build a :class:`Controller`. The functions are
compiled once with an explicit signature and numba's on-disk cache, so the engine, whose loop
takes them as first-class function values of type :data:`CONTROLLER_FUNCTION_TYPE`, never
recompiles in a new process. Output functions must be *total*: python-control evaluates them
with all-zero inputs while it resolves an interconnection (python-control-notes.md G2), so
guard every division by V, dynamic pressure and the like.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping
from types import MappingProxyType
from typing import TYPE_CHECKING

import numpy as np
from numba import njit, types

from fahvctl.jitcache import compile_fresh
from fahvctl.model import physics

if TYPE_CHECKING:  # python-control is imported lazily: it costs ~1 s at import
    import control as ct

__all__ = [
    "REFERENCE_NAMES",
    "CONTROL_OUTPUT_NAMES",
    "CONTROLLER_SIGNATURE",
    "CONTROLLER_FUNCTION_TYPE",
    "Controller",
    "controller_function",
    "controller_system",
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

CONTROL_OUTPUT_NAMES = ("Phi_c_cmd", "delta_e_cmd")
"""The first two entries of a controller output: commanded fuel-equivalence ratio [-] and
commanded elevator [rad], before the actuator and fault block."""

_VEC = types.float64[::1]

CONTROLLER_SIGNATURE = _VEC(types.float64, _VEC, _VEC, _VEC, _VEC)
"""numba signature of ``deriv`` and ``output``: ``float64[::1](t, z, y, r, p)``."""

CONTROLLER_FUNCTION_TYPE = types.FunctionType(CONTROLLER_SIGNATURE)
"""First-class numba function type the engine loop declares for controller functions."""


def controller_function(pyfunc: Callable, depends_on: tuple = ()) -> Callable:
    """Compile a python function with the controller contract's signature.

    Parameters
    ----------
    pyfunc : callable
        ``pyfunc(t, z, y, r, p) -> ndarray`` written in numba-compatible python, defined at
        module level in a file (numba caches by file and name).
    depends_on : tuple of modules, optional
        Modules whose compiled functions ``pyfunc`` calls (a control law in another file).
        The physics, the parameter layout and the generated input-output linearization are
        always included. When any of their sources changes, the cached code is recompiled
        (:mod:`fahvctl.jitcache`); numba alone would keep the stale callee.

    Returns
    -------
    numba dispatcher
        Compiled eagerly for :data:`CONTROLLER_SIGNATURE`, with ``cache=True`` and numpy's
        error model (a division by zero gives inf or nan, which the engine reports, instead of
        raising inside the loop).

    Examples
    --------
    >>> import numpy as np
    >>> def _zero_state(t, z, y, r, p):
    ...     return np.zeros(0)
    >>> f = controller_function(_zero_state)  # doctest: +SKIP
    """
    import inspect

    from fahvctl.model import _iolin_generated, layout, physics

    files = [inspect.getfile(pyfunc), physics.__file__, layout.__file__]
    files += [_iolin_generated.__file__] + [m.__file__ for m in depends_on]
    name = f"{pyfunc.__module__}.{pyfunc.__qualname__}"
    return compile_fresh(
        lambda: njit(CONTROLLER_SIGNATURE, cache=True, error_model="numpy")(pyfunc), name, files
    )


def _plain(value):
    """Mappings (incl. read-only proxies) as plain dicts, recursively, for pickling."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    return value


def _rebuild(cls, fields):
    return cls(**fields)


def _reduce_frozen(obj):
    """Pickle support for frozen dataclasses holding read-only mappings."""
    fields = {f.name: _plain(getattr(obj, f.name)) for f in dataclasses.fields(obj) if f.init}
    return (_rebuild, (type(obj), fields))


def _readonly(values, name: str) -> np.ndarray:
    arr = np.array(values, dtype=float).reshape(-1)
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite")
    arr.setflags(write=False)
    return arr


def _is_compiled(func) -> bool:
    sigs = getattr(func, "signatures", None)
    return sigs is not None and any(tuple(s) == tuple(CONTROLLER_SIGNATURE.args) for s in sigs)


@dataclasses.dataclass(frozen=True, kw_only=True)
class Controller:
    """A controller obeying the contract of this module.

    Attributes
    ----------
    name : str
        Short name (used in provenance and as the python-control system name).
    deriv : numba dispatcher
        ``deriv(t, z, y, r, p) -> dz/dt`` [controller state units per s].
    output : numba dispatcher
        ``output(t, z, y, r, p) -> [Phi_c_cmd, delta_e_cmd, diagnostics...]``.
    params : ndarray
        Flat read-only parameter vector ``p``.
    z0 : ndarray
        Initial controller state (read-only); its length is the number of states.
    state_names : tuple of str
        Controller state names, one per entry of ``z0``.
    diagnostic_names : tuple of str
        Names of the outputs after the two commands (recorded by the engine).
    provenance : Mapping
        JSON-ready description of the design (method, weights, trim point...).
    """

    name: str
    deriv: Callable
    output: Callable
    params: np.ndarray
    z0: np.ndarray
    state_names: tuple[str, ...]
    diagnostic_names: tuple[str, ...] = ()
    provenance: Mapping = dataclasses.field(default_factory=lambda: MappingProxyType({}))

    def __post_init__(self):
        object.__setattr__(self, "params", _readonly(self.params, "params"))
        object.__setattr__(self, "z0", _readonly(self.z0, "z0"))
        object.__setattr__(self, "state_names", tuple(self.state_names))
        object.__setattr__(self, "diagnostic_names", tuple(self.diagnostic_names))
        object.__setattr__(self, "provenance", MappingProxyType(dict(self.provenance)))
        if len(self.state_names) != self.z0.size:
            raise ValueError(
                f"{self.name}: {len(self.state_names)} state names for {self.z0.size} states"
            )
        for label in ("deriv", "output"):
            if not _is_compiled(getattr(self, label)):
                raise TypeError(
                    f"{self.name}: {label} must be compiled with controller_function() "
                    "(the contract signature float64[::1](t, z, y, r, p))"
                )
        names = self.state_names + CONTROL_OUTPUT_NAMES + self.diagnostic_names
        if len(set(names)) != len(names):
            raise ValueError(f"{self.name}: state and output names must be unique")

    def __reduce__(self):
        return _reduce_frozen(self)

    @property
    def nstates(self) -> int:
        """Number of controller states."""
        return int(self.z0.size)

    @property
    def output_names(self) -> tuple[str, ...]:
        """``("Phi_c_cmd", "delta_e_cmd")`` followed by :attr:`diagnostic_names`."""
        return CONTROL_OUTPUT_NAMES + self.diagnostic_names

    def evaluate(self, t: float, z, y, r) -> tuple[np.ndarray, np.ndarray]:
        """Evaluate ``(deriv, output)`` once from python (for checks and notebooks).

        Parameters
        ----------
        t : float
            Time [s].
        z, y, r : array_like
            Controller state, plant state (13) and reference (9).

        Returns
        -------
        tuple of ndarray
            ``(dz/dt, output)``.
        """
        args = (
            float(t),
            np.array(z, dtype=float).reshape(-1),
            np.array(y, dtype=float).reshape(-1),
            np.array(r, dtype=float).reshape(-1),
            np.array(self.params),
        )
        return self.deriv(*args), self.output(*args)


def controller_system(controller: Controller, *, name: str | None = None) -> ct.NonlinearIOSystem:
    """Wrap a controller as a continuous-time python-control system.

    Parameters
    ----------
    controller : Controller
        The controller; its compiled ``deriv`` and ``output`` are called unchanged.
    name : str, optional
        System name (default: the controller's name).

    Returns
    -------
    control.NonlinearIOSystem
        States: the controller's state names. Inputs: the 13 plant state names followed by
        :data:`REFERENCE_NAMES`. Outputs: :attr:`Controller.output_names`. The parameter
        vector travels in a closure, not in python-control's shared ``params``.
    """
    import control as ct

    p = np.array(controller.params)
    ny = physics.N_STATES
    nr = len(REFERENCE_NAMES)
    deriv = controller.deriv
    output = controller.output

    def split(x, u):
        x = np.array(x, dtype=float).reshape(-1)
        u = np.array(u, dtype=float).reshape(-1)
        return x, np.ascontiguousarray(u[:ny]), np.ascontiguousarray(u[ny : ny + nr])

    def updfcn(t, x, u, _params):
        z, y, r = split(x, u)
        return deriv(float(t), z, y, r, p)

    def outfcn(t, x, u, _params):
        z, y, r = split(x, u)
        return output(float(t), z, y, r, p)

    return ct.nlsys(
        updfcn if controller.nstates else None,
        outfcn,
        states=list(controller.state_names) if controller.nstates else None,
        inputs=list(physics.STATE_NAMES) + list(REFERENCE_NAMES),
        outputs=list(controller.output_names),
        name=name or controller.name,
    )
