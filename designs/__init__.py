"""Controller designs, installed as ``fahvctl.designs``, with their TOML design files.

Build any design through the registry::

    import fahvctl as fc
    fc.designs.names()                       # ('lqr', 'lmi', 'slc', 'afts-smc', ...)
    ctrl = fc.designs.create("lqr", trim_point, schedule_dynamic_pressure=True)
    ctrl = fc.designs.create("my_pkg.pid:create", trim_point)   # a design in your own file

Every factory has the signature ``factory(trim_point, *, design=None, **options)`` and returns
a :class:`fahvctl.sim.controllers.Controller` (:mod:`~fahvctl.designs.registry`). The designs:
the seed's adaptive finite-time SMC (:mod:`~fahvctl.designs.smc_law`,
:mod:`~fahvctl.designs.smc`, design file ``wang2013.toml``), its ablations
(:mod:`~fahvctl.designs.ablations`), and the comparison designs: LQR
(:mod:`~fahvctl.designs.lqr`) and LMI (:mod:`~fahvctl.designs.lmi`) on one state-feedback law
(:mod:`~fahvctl.designs.statefeedback`), and sequential loop closure
(:mod:`~fahvctl.designs.slc`).

May import: :mod:`fahvctl.model`, :mod:`fahvctl.sim` and the top-level helpers. Never imports
from ``fahvctl.studies`` or ``fahvctl.commands``.
"""

from fahvctl.designs.registry import create, entries, names, resolve

__all__ = ["create", "entries", "names", "resolve"]
