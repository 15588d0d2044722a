"""``fahvctl report``: the trim and linearization report at the nominal point."""

from __future__ import annotations

from fahvctl.commands.linearize import format_linear
from fahvctl.commands.trim import format_trim
from fahvctl.model.linearize import linearize
from fahvctl.model.parameters import load_parameters
from fahvctl.model.trim import trim


def register(sub) -> None:
    """Add the ``report`` subcommand."""
    p = sub.add_parser(
        "report", help="trim and linearization report at Mach 8, 85 kft for both parameter sets"
    )
    p.add_argument("--velocity", type=float, default=7846.4, help="airspeed [ft/s]")
    p.add_argument("--altitude", type=float, default=85000.0, help="altitude [ft]")
    p.add_argument(
        "--models",
        default="parker2007-rigid,flexible",
        help="comma-separated parameter sets (names or paths)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    """Print trim and modal analysis for each model; exit 1 if any trim fails."""
    status = 0
    for name in args.models.split(","):
        params = load_parameters(name.strip())
        print("=" * 78)
        tp = trim(args.velocity, args.altitude, 0.0, params)
        print(format_trim(tp))
        if not tp.success:
            status = 1
            continue
        print()
        print(format_linear(linearize(None, tp)))
    return status
