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


def register(sub) -> None:
    """Add the ``compare`` subcommand."""
    p = sub.add_parser("compare", help="comparative study of the controllers over scenarios")
    p.add_argument("--out", required=True, metavar="DIR", help="output folder")
    p.add_argument(
        "--scenarios", metavar="LIST", help="comma-separated names or paths (default: all)"
    )
    p.add_argument("--controllers", metavar="LIST", help="comma-separated names (default: all)")
    p.add_argument("--t-final", type=finite_float, default=None, help="horizon override [s]")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(func=run)


def run(args) -> int:
    """Run the study and write the report."""
    from fahvctl.studies.compare import run_comparison
    from fahvctl.studies.report_html import write_report

    comp = run_comparison(
        _names(args.scenarios),
        _names(args.controllers),
        t_final=args.t_final,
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
