"""``fahvctl verify DIR``: check a results folder against its ``manifest.json``.

Exit status: 0 when every listed file is present and intact and no other file is there, 1
when a file is missing, altered or not listed, 2 when DIR is not a fahvctl results folder.
"""

from __future__ import annotations

import sys
from pathlib import Path


def register(sub) -> None:
    """Add the ``verify`` subcommand."""
    p = sub.add_parser(
        "verify", help="check a results folder against its manifest (sha256 and size)"
    )
    p.add_argument("folder", type=Path, metavar="DIR", help="a folder a study wrote")
    p.set_defaults(func=run)


def run(args) -> int:
    """Verify the folder; exit 1 if it is not intact."""
    from fahvctl.studies.outputs import verify

    check = verify(args.folder)
    print(f"{args.folder}: {check.message}")
    if not check.ok:
        print(f"fahvctl verify: {args.folder} is not intact", file=sys.stderr)
        return 1
    return 0
