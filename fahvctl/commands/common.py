"""Argument helpers shared by subcommands."""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

from fahvctl.model.parameters import VehicleParameters, builtin_sets, load_parameters

__all__ = [
    "add_output_arguments",
    "add_controller_argument",
    "add_condition_arguments",
    "add_model_argument",
    "add_truth_argument",
    "model_from_args",
    "print_json",
    "finite_float",
    "positive_int",
    "cli_options",
    "controller_option",
]


def add_output_arguments(parser) -> None:
    """Add a study's ``--out DIR`` and ``--overwrite``."""
    parser.add_argument("--out", required=True, type=Path, metavar="DIR", help="output folder")
    parser.add_argument(
        "--overwrite",
        action="store_true",
        help="replace an output folder that already holds files (replaced whole, at the end; "
        "default: refuse)",
    )


def add_model_argument(parser, default: str = "flexible") -> None:
    """Add ``--model NAME|PATH``."""
    parser.add_argument(
        "--model",
        default=default,
        metavar="NAME|PATH",
        help=(
            f"parameter set: a built-in name ({', '.join(builtin_sets())}) or a TOML path "
            f"(default: {default})"
        ),
    )


def add_controller_argument(parser, default: str = "lqr") -> None:
    """Add ``--controller NAME|module:function`` and ``--design PATH``."""
    from fahvctl.designs.registry import names

    parser.add_argument(
        "--controller",
        default=default,
        metavar="NAME|module:function",
        help=f"controller: a registered design ({', '.join(names())}) or a "
        f"'package.module:function' factory (default: {default}; list: fahvctl designs)",
    )
    parser.add_argument(
        "--design",
        default=None,
        metavar="NAME|PATH",
        help="the controller's design file (default: the design's own)",
    )


def add_truth_argument(parser) -> None:
    """Add ``--truth NAME``: the plant simulated (:mod:`fahvctl.model.truth`)."""
    from fahvctl.model.truth import DEFAULT_TRUTH, TRUTHS

    parser.add_argument(
        "--truth",
        choices=tuple(TRUTHS),
        default=DEFAULT_TRUTH,
        help="plant simulated: "
        + "; ".join(f"{name}: {meaning}" for name, (_, meaning) in TRUTHS.items())
        + f" (default: {DEFAULT_TRUTH})",
    )


def model_from_args(args) -> VehicleParameters:
    """Load the parameter set named by ``--model``."""
    return load_parameters(args.model)


def finite_float(text: str) -> float:
    """argparse type: a finite float."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not a number: {text!r}") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"must be finite: {text!r}")
    return value


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be at least 1, got {value}")
    return value


positive_int.__name__ = "integer"


finite_float.__name__ = "number"


def print_json(obj) -> None:
    """Print JSON to stdout (sorted keys, indented)."""
    json.dump(obj, sys.stdout, indent=2, sort_keys=True)
    sys.stdout.write("\n")


def add_condition_arguments(parser) -> None:
    """Add the flight condition (``--velocity``, ``--altitude``, ``--gamma-deg``), ``--model``
    and ``--json``."""
    parser.add_argument(
        "--velocity", type=finite_float, required=True, help="airspeed [ft/s], in (0, 30000]"
    )
    parser.add_argument(
        "--altitude", type=finite_float, required=True, help="altitude [ft], in [0, 300000]"
    )
    parser.add_argument(
        "--gamma-deg",
        type=finite_float,
        default=0.0,
        help="flight-path angle [deg], in (-90, 90) (default: 0 deg)",
    )
    add_model_argument(parser)
    parser.add_argument("--json", action="store_true", help="print JSON")


def cli_options(args) -> dict:
    """Every option of a parsed command line, JSON-ready (for the provenance's overrides)."""
    skip = {"func", "command", "study"}
    out = {}
    for key, value in sorted(vars(args).items()):
        if key in skip or callable(value):
            continue
        out[key] = value if value is None or isinstance(value, bool | int | float) else str(value)
    return out


def controller_option(text: str) -> tuple[str, object]:
    """``KEY=VALUE`` of ``--option``: VALUE as a TOML value (``true``, ``3``, ``0.5``,
    ``"text"``), else as the plain string (``derivatives=eso``)."""
    import tomllib

    key, sep, value = text.partition("=")
    key = key.strip()
    if not sep or not key.isidentifier():
        raise argparse.ArgumentTypeError(f"expected KEY=VALUE with KEY a name, got {text!r}")
    try:
        parsed = tomllib.loads(f"v = {value.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        parsed = value.strip()
    return key, parsed
