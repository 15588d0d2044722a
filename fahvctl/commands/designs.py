"""``fahvctl designs``: the registered controller designs, one line each."""

from __future__ import annotations

from fahvctl.commands.common import print_json


def register(sub) -> None:
    """Add the ``designs`` subcommand."""
    p = sub.add_parser(
        "designs",
        help="list the registered controller designs (names usable wherever a controller is "
        "asked for)",
    )
    p.add_argument("--json", action="store_true", help="print the registry as JSON")
    p.set_defaults(func=run)


def run(args) -> int:
    """Print each design's name, source, default design file and description."""
    from fahvctl.designs.registry import entries

    rows = [
        {
            "name": e.name,
            "factory": e.target,
            "source": e.source,
            "design_file": e.design_file,
            "description": e.description,
        }
        for e in entries()
    ]
    if args.json:
        print_json(rows)
        return 0
    width = max(len(r["name"]) for r in rows)
    for r in rows:
        file = f" [{r['design_file']}.toml]" if r["design_file"] else ""
        print(f"{r['name']:{width}s}  {r['description']}{file}")
    print(
        "\nAlso accepted wherever a controller is asked for: a 'package.module:function' "
        "factory,\nfactory(trim_point, *, design=None, **options) -> Controller "
        "(docs/contract.md)."
    )
    return 0
