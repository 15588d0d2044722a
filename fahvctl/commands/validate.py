"""``fahvctl validate DESIGN.toml``: run every gain-selection and trim check on a design file.

Exit 0 when every check passes, 1 when any fails, 2 when the file cannot be read or is
malformed (a one-line reason on stderr). ``INFO`` lines are informational and ``WARN`` lines
are warnings (for example the leakage equilibrium of theta_hat, docs/smc-analysis.md s2):
neither fails a design.

The checks are those of the adaptive finite-time sliding-mode designs (files without a
``[meta] kind``, such as ``wang2013``). A design file of another kind (``kind = "lqr"``,
``"lmi"``, ``"slc"``) is read with its own loader, so a malformed one is still reported as
such; a well-formed one exits 2 with a message saying that validate has no checks for that
kind, which is not a claim that the file is broken.
"""

from __future__ import annotations

import sys

from fahvctl.commands.common import print_json


def register(sub) -> None:
    """Add the ``validate`` subcommand."""
    p = sub.add_parser(
        "validate",
        help="check a sliding-mode design file (Hurwitz, eq. 13 exponents, ranges, trim)",
    )
    p.add_argument(
        "design",
        metavar="DESIGN.toml",
        help="design file path or built-in name (sliding-mode designs: wang2013)",
    )
    p.add_argument("--json", action="store_true", help="print JSON")
    p.add_argument(
        "--no-trim", action="store_true", help="skip the trim checks at [operating_point]"
    )
    p.set_defaults(func=run)


def _value_text(value) -> str:
    from fractions import Fraction

    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, float):
        return f"{value:.4g}"
    if isinstance(value, Fraction):
        return str(value)
    if isinstance(value, (list, tuple)):
        return ", ".join(_value_text(v) for v in value)
    return str(value)


def format_report(report) -> str:
    """The human-readable table of every check."""
    rows = []
    for c in report.checks:
        info = c.requirement.startswith("informational")
        status = "INFO" if info else ("PASS" if c.passed else "FAIL")
        if c.passed and c.requirement.startswith("warning"):
            status = "WARN"
        rows.append((status, c.name, _value_text(c.value), c.message))
    w_name = max(len(r[1]) for r in rows)
    w_val = min(max(len(r[2]) for r in rows), 14)
    lines = [f"design     {report.design.name} ({report.design.origin})"]
    lines.append(f"{'':4s}  {'check':{w_name}s}  {'value':>{w_val}s}  message")
    for status, name, value, message in rows:
        lines.append(f"{status:4s}  {name:{w_name}s}  {value:>{w_val}s}  {message}")
    n_fail = len(report.failures())
    lines.append(
        "result     "
        + ("all checks pass" if report.passed else f"{n_fail} check(s) FAILED")
        + f" ({len(rows)} checks)"
    )
    return "\n".join(lines)


_OTHER_KINDS = {
    "lqr": ("fahvctl.designs.lqr", "load_lqr_design"),
    "lmi": ("fahvctl.designs.lmi", "load_lmi_design"),
    "slc": ("fahvctl.designs.slc", "load_slc_design"),
}
"""Design kinds validate has no checks for, with the loader that reads each."""


def _refuse_other_kinds(source: str) -> None:
    """For a design file with a ``[meta] kind``: read it with its kind's loader, then say
    plainly that validate checks sliding-mode designs only (exit 2)."""
    import importlib

    from fahvctl.designs.design_files import design_kind
    from fahvctl.errors import InputError

    try:
        kind = design_kind(source)
    except InputError:
        return  # not readable as TOML: load_design reports it in its own words
    if kind is None:
        return
    if kind in _OTHER_KINDS:
        module, loader = _OTHER_KINDS[kind]
        getattr(importlib.import_module(module), loader)(source)  # malformed: its own error
        raise InputError(
            f"{source}: a well-formed {kind!r} design file; validate has no checks for "
            f"{kind!r} designs yet (it checks sliding-mode designs, files without [meta] kind, "
            "such as wang2013)"
        )
    raise InputError(
        f"{source}: meta.kind: unknown design kind {kind!r} (validate checks sliding-mode "
        f"designs, files without [meta] kind; other known kinds: {', '.join(_OTHER_KINDS)})"
    )


def run(args) -> int:
    """Load, check, print; 0 if all pass, 1 otherwise (2 for a bad file, via the CLI)."""
    from fahvctl.analysis.validate import validate_design
    from fahvctl.designs.smc_design import load_design

    _refuse_other_kinds(args.design)
    design = load_design(args.design)
    report = validate_design(design, trim=not args.no_trim)
    if args.json:
        print_json(report.as_dict())
    else:
        print(format_report(report))
    if not report.passed:
        names = ", ".join(c.name for c in report.failures())
        print(
            f"fahvctl validate: {len(report.failures())} check(s) failed: {names}", file=sys.stderr
        )
        return 1
    return 0
