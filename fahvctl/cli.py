"""The ``fahvctl`` command line.

Each subcommand lives in its own module under :mod:`fahvctl.commands`, which provides
``register(subparsers)``; the parser it adds sets ``func(args) -> int``. Every failure becomes
a one-line reason on stderr and a non-zero exit, never a traceback:

- ``1``: the command ran and its result is a failure (a failed check, a failed trim);
- ``2``: bad input (unreadable or malformed file, bad argument);
- ``3``: an internal error (a bug: please report it).
"""

from __future__ import annotations

import argparse
import importlib
import sys

from fahvctl.errors import FahvctlError

__all__ = ["main", "COMMAND_MODULES"]

COMMAND_MODULES = (
    "report",
    "trim",
    "linearize",
    "validate",
    "designs",
    "simulate",
    "study",
    "compare",
    "verify",
    "campaign",
)
"""Subcommand modules, in the order ``fahvctl --help`` lists them."""


class OneLineParser(argparse.ArgumentParser):
    """An argument parser whose usage errors are one line on stderr, with exit 2."""

    def error(self, message):
        """Print ``<prog>: <message> (see <prog> --help)`` and exit 2."""
        text = " ".join(str(message).split())
        self.exit(2, f"{self.prog}: {text} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available subcommand registered."""
    parser = OneLineParser(
        prog="fahvctl",
        description="Control design for the flexible air-breathing hypersonic vehicle.",
    )
    from fahvctl import __version__

    parser.add_argument("--version", action="version", version=f"fahvctl {__version__}")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name in COMMAND_MODULES:
        modname = f"fahvctl.commands.{name}"
        try:
            module = importlib.import_module(modname)
        except ModuleNotFoundError as exc:
            if exc.name == modname:
                continue  # not built yet
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a usage error (one line, exit 2)
        return int(exc.code or 0) if not isinstance(exc.code, str) else 2
    try:
        return int(args.func(args) or 0)
    except FahvctlError as exc:
        text = " ".join(str(exc).split())
        print(f"fahvctl {args.command}: {text}", file=sys.stderr)
        return exc.exit_code
    except KeyboardInterrupt:
        print(f"fahvctl {args.command}: interrupted", file=sys.stderr)
        return 130
    except Exception as exc:  # noqa: BLE001 - the CLI never shows a traceback
        print(
            f"fahvctl {args.command}: internal error: {type(exc).__name__}: "
            + " ".join(str(exc).split()),
            file=sys.stderr,
        )
        return 3


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
