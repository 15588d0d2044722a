"""Simulation: block contracts, the sampled-data engine and what it produces.

The controller contract (:mod:`~fahvctl.sim.controllers`), reference generators
(:mod:`~fahvctl.sim.references`), actuators and faults (:mod:`~fahvctl.sim.actuators`), the
engine (:mod:`~fahvctl.sim.engine`, exported as :func:`fahvctl.simulate`), its named result
(:mod:`~fahvctl.sim.results`), metrics computed from a result (:mod:`~fahvctl.sim.metrics`)
and the same closed loop in python-control (:mod:`~fahvctl.sim.reference_path`), the engine's
test oracle.

May import: :mod:`fahvctl.model` and the top-level helpers. Never imports from
``fahvctl.designs``, ``fahvctl.analysis``, ``fahvctl.studies`` or ``fahvctl.commands``.
"""
