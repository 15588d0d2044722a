"""fahvctl: control design for the flexible air-breathing hypersonic vehicle.

The package follows the data flow of a control study::

    parameters -> physics -> plant -> trim -> linearize / iolin -> designs, faults
        -> simulate -> metrics -> report

``fahvctl.parameters`` loads a TOML parameter set; ``fahvctl.physics`` holds the equations
(written once, compiled with numba); ``fahvctl.plant`` wraps them as a python-control
system; ``fahvctl.trim`` and ``fahvctl.linearize`` find and linearize operating points.
"""

from importlib.metadata import PackageNotFoundError, version

try:
    __version__ = version("fahvctl")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0+unknown"

from fahvctl.parameters import ParameterError, VehicleParameters, load_parameters  # noqa: E402

# Functions that share a name with their module are imported eagerly: once a submodule is
# imported, Python binds the package attribute to the module, which would shadow a lazy name.
from fahvctl.trim import TrimPoint, trim, trim_map  # noqa: E402

# Heavier entry points load on first use: python-control alone costs about 1 s to import,
# which a fresh process running only the compiled simulator does not need.
_LAZY = {
    "plant_system": "fahvctl.plant",
    "simulate": "fahvctl.engine",
    "simulate_many": "fahvctl.engine",
    "SimulationResult": "fahvctl.results",
}

__all__ = [
    "__version__",
    "ParameterError",
    "VehicleParameters",
    "load_parameters",
    "TrimPoint",
    "trim",
    "trim_map",
    *_LAZY,
]


def __getattr__(name):
    if name in _LAZY:
        import importlib

        value = getattr(importlib.import_module(_LAZY[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'fahvctl' has no attribute {name!r}")
