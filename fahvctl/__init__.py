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
from fahvctl.plant import plant_system  # noqa: E402
from fahvctl.trim import TrimPoint, trim, trim_map  # noqa: E402

__all__ = [
    "__version__",
    "ParameterError",
    "VehicleParameters",
    "load_parameters",
    "plant_system",
    "TrimPoint",
    "trim",
    "trim_map",
]
