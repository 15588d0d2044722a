"""Ranges that every input path shares: flight conditions, horizons and sample counts.

Stated once, here, and used by the command line's checks (:mod:`fahvctl.commands.checks`),
the scenario loader and ``fahvctl validate``'s operating-point check. Each range is a dict of
:func:`fahvctl.tomlfiles.check_range` keywords. Like :mod:`fahvctl.errors`, this module
imports nothing from fahvctl.
"""

from __future__ import annotations

import math
from types import MappingProxyType

__all__ = [
    "ALTITUDE",
    "DELTA_ALTITUDE",
    "DELTA_VELOCITY",
    "GAMMA_DEG",
    "GAMMA_RAD",
    "MAX_HORIZON",
    "MAX_SAMPLES",
    "MAX_SUBSTEPS",
    "SAMPLE_TIME",
    "VELOCITY",
]

VELOCITY = MappingProxyType({"low": 0.0, "high": 30000.0, "low_open": True, "units": "ft/s"})
"""Airspeed [ft/s]: positive; 30,000 ft/s is about Mach 30 at 85 kft."""
ALTITUDE = MappingProxyType({"low": 0.0, "high": 300000.0, "units": "ft"})
"""Altitude [ft]."""
GAMMA_DEG = MappingProxyType(
    {"low": -90.0, "high": 90.0, "low_open": True, "high_open": True, "units": "deg"}
)
"""Flight-path angle [deg]."""
GAMMA_RAD = MappingProxyType(
    {"low": -math.pi / 2, "high": math.pi / 2, "low_open": True, "high_open": True, "units": "rad"}
)
"""Flight-path angle [rad]."""
DELTA_VELOCITY = MappingProxyType({"low": -10000.0, "high": 10000.0, "units": "ft/s"})
"""Airspeed step [ft/s]."""
DELTA_ALTITUDE = MappingProxyType({"low": -100000.0, "high": 100000.0, "units": "ft"})
"""Altitude step [ft]."""
SAMPLE_TIME = MappingProxyType({"low": 0.0, "high": 1.0, "low_open": True, "units": "s"})
"""Controller sample time [s]."""
MAX_HORIZON = 1e5
"""Longest horizon [s] (about 28 h of flight)."""
MAX_SAMPLES = 2_000_000
"""Most samples in one run (200 s at 0.1 ms). The seed studies record every sample, so this
bounds each run's memory (a few hundred MB) and time."""
MAX_SUBSTEPS = 1000
"""Most RK4 steps per sample."""
