"""``fahvctl compare``: every controller in every scenario, an HTML report and CSV tables.

Exit status: 0 when the study ran and the report was written (diverged runs are reported in
it, not raised), 1 when no run completed, 2 for bad input (unknown scenario or controller).
"""

from __future__ import annotations

import sys

from fahvctl.commands.common import finite_float


def _names(text: str | None):
    if text is None:
        return None
    names = [n.strip() for n in text.split(",") if n.strip()]
    return names or None


def _controller_names() -> tuple[str, ...]:
    """The registry's designs (built-in and installed plugins)."""
    from fahvctl.designs.registry import names

    return tuple(names())


def register(sub) -> None:
    """Add the ``compare`` subcommand."""
    from fahvctl.studies.scenarios import COMPARISON_SCENARIOS, builtin_scenarios

    p = sub.add_parser("compare", help="comparative study of the controllers over scenarios")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--scenarios",
        metavar="LIST",
        help="comma-separated scenario names or .toml paths; built-in: "
        f"{', '.join(builtin_scenarios())} (default: {','.join(COMPARISON_SCENARIOS)})",
    )
    p.add_argument(
        "--controllers",
        metavar="LIST",
        help=f"comma-separated controller names: {', '.join(_controller_names())} (default: all)",
    )
    p.add_argument(
        "--t-final",
        type=finite_float,
        default=None,
        help="horizon override [s], at least one 1 ms sample; rounded to whole samples with "
        "a note (default: each scenario's own t_final)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the study and write the report."""
    from fahvctl.commands import checks
    from fahvctl.studies.compare import run_comparison
    from fahvctl.studies.report_html import write_report
    from fahvctl.studies.scenarios import COMPARISON_SCENARIOS, load_scenario

    sample_time = 1e-3  # the comparison's sample time (run_comparison's default)
    t_final = args.t_final
    if t_final is not None:
        t_final = checks.check_horizon(t_final, sample_time)
    else:  # every scenario's own horizon, checked before any run
        for name in _names(args.scenarios) or COMPARISON_SCENARIOS:
            s = load_scenario(name)
            checks.check_horizon(
                s.t_final, sample_time, name=f"{s.origin}: maneuver.t_final", sample_name="1 ms"
            )
    comp = run_comparison(
        _names(args.scenarios),
        _names(args.controllers),
        t_final=t_final,
        progress=not args.no_progress,
    )
    paths = write_report(comp, args.out)
    print(f"{comp.message}; report: {paths['html']}")
    for scen, ranking in comp.rankings.items():
        best = ranking[0]
        print(f"  {scen:18s} best: {best[1]} ({best[3]})")
    if not comp.success:
        print("fahvctl compare: no run completed", file=sys.stderr)
        return 1
    return 0
