"""Monte-Carlo and envelope campaigns: spec files, seeded sampling, execution and the store.

The data flow, one module each:

``spec``
    The campaign file (TOML): base scenario, dispersions, conditions, controllers, sampling.
``sampling``
    Run ``i``'s inputs from (spec, seed, ``i``) alone.
``runner``
    Runs batches of runs locally or on a Dask cluster and commits each finished batch.
``store``
    The SQLite store (WAL) and the :class:`~fahvctl.campaigns.store.RunTable` the analysis
    reads.

Submodules are imported on use: ``import fahvctl.campaigns.store``.
"""
