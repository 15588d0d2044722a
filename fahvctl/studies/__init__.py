"""Studies: experiments as data, and the reports they write.

Scenarios (:mod:`~fahvctl.studies.scenarios`, TOML files in ``data/``), the seed and
sample-time studies (:mod:`~fahvctl.studies.seed`), the comparative study
(:mod:`~fahvctl.studies.compare`), and their presentation: figures
(:mod:`~fahvctl.studies.plots`), Markdown reports (:mod:`~fahvctl.studies.report`) and the
HTML report (:mod:`~fahvctl.studies.report_html`).

May import: :mod:`fahvctl.model`, :mod:`fahvctl.sim`, :mod:`fahvctl.designs` (through its
registry), :mod:`fahvctl.analysis` and the top-level helpers. Never imports from
``fahvctl.commands``.
"""
