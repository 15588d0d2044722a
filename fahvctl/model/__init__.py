"""The vehicle model: the bottom layer of fahvctl.

Parameter sets as TOML data (:mod:`~fahvctl.model.parameters`, files in ``data/``), the
equations of motion written once (:mod:`~fahvctl.model.physics`, compiled with numba), the
plant as a python-control system (:mod:`~fahvctl.model.plant`), trim and linearization, and
the input-output linearization (V''' and h'''') derived symbolically by
:mod:`~fahvctl.model.codegen` into :mod:`~fahvctl.model._iolin_generated`.

May import: numpy, scipy, numba, python-control, sympy (codegen only) and the top-level
helpers :mod:`fahvctl.errors`, :mod:`fahvctl.tomlfiles`, :mod:`fahvctl.jitcache`. Never imports
from ``fahvctl.sim``, ``fahvctl.designs``, ``fahvctl.analysis``, ``fahvctl.studies`` or
``fahvctl.commands``.
"""
