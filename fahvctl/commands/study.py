"""``fahvctl study``: the seed paper's study and the sample-time study."""

from __future__ import annotations

import shlex
import sys
import time
from pathlib import Path

from fahvctl.commands.common import finite_float
from fahvctl.errors import InputError


def register(sub) -> None:
    """Add ``study seed`` and ``study sample-time``."""
    p = sub.add_parser("study", help="reproducible studies (seed paper, sample time)")
    studies = p.add_subparsers(dest="study", required=True, metavar="STUDY")

    s = studies.add_parser("seed", help="reproduce the seed paper's Section 4 (Figs. 1-4)")
    _common(s)
    s.add_argument(
        "--fault-location",
        choices=("actuator", "virtual_input"),
        default="actuator",
        help="where E acts: the physical actuators (default) or the paper's U = B u",
    )
    s.add_argument(
        "--compare-model",
        default="parker2007-rigid",
        metavar="NAME|PATH",
        help="second parameter set to run and compare (default parker2007-rigid; 'none')",
    )
    s.add_argument(
        "--no-regularization-sweep",
        action="store_true",
        help="skip the s/||s|| regularization sweep",
    )
    s.set_defaults(func=run_seed)

    t = studies.add_parser(
        "sample-time", help="tracking error, sliding variables and chattering vs sample time"
    )
    _common(t, sample_time=False)
    t.add_argument(
        "--sample-times-ms",
        default="4,2,1.5,1,0.5,0.25",
        help="comma-separated controller sample times [ms] (default 4,2,1.5,1,0.5,0.25)",
    )
    t.add_argument(
        "--variants",
        default="paper,calibrated",
        help="comma-separated: paper (the paper's law), calibrated (trim-offset chain)",
    )
    t.set_defaults(func=run_sample_time)


def _common(p, sample_time: bool = True) -> None:
    p.add_argument("--out", required=True, type=Path, help="output folder")
    p.add_argument("--model", default="flexible", metavar="NAME|PATH", help="truth model")
    p.add_argument("--design", default="wang2013", metavar="PATH", help="SMC design file")
    p.add_argument("--t-final", type=finite_float, default=200.0, help="horizon [s]")
    if sample_time:
        p.add_argument(
            "--sample-time-ms", type=finite_float, default=1.0, help="controller period [ms]"
        )
    p.add_argument(
        "--prefilter",
        choices=("second-order", "fifth-order"),
        default="second-order",
        help="the seed's second-order prefilter (default) or the smoother fifth-order one",
    )


def _check(args) -> None:
    if args.t_final <= 0:
        raise InputError(f"--t-final must be positive, got {args.t_final}")
    if getattr(args, "sample_time_ms", 1.0) <= 0:
        raise InputError("--sample-time-ms must be positive")
    from fahvctl.designs.smc_design import load_design
    from fahvctl.model.parameters import load_parameters

    load_parameters(args.model)  # fail early, with the loader's message
    load_design(args.design)


def run_seed(args) -> int:
    """Run the seed study and write its outputs."""
    _check(args)
    from fahvctl.studies import seed as study
    from fahvctl.studies.report import write_seed_study

    other = None if args.compare_model.lower() == "none" else args.compare_model
    cases = study.seed_cases(
        model=args.model,
        design=args.design,
        t_final=args.t_final,
        sample_time=args.sample_time_ms * 1e-3,
        prefilter=args.prefilter,
        fault_location=args.fault_location,
        other_model=other,
    )
    sweep = [] if args.no_regularization_sweep else study.regularization_cases(cases[0])
    t0 = time.perf_counter()
    print(f"fahvctl study seed: {len(cases) + len(sweep)} runs -> {args.out}", file=sys.stderr)
    results = study.run_cases(cases + sweep)
    command = "fahvctl " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    doc = write_seed_study(args.out, results[: len(cases)], results[len(cases) :], command)
    _summary(doc, args.out, time.perf_counter() - t0)
    return 0


def _summary(doc, out, seconds) -> None:
    head = doc["cases"][doc["headline_case"]]
    print(f"wrote {out}/report.md, metrics.json, figures and time histories ({seconds:.1f} s)")
    for label, case in doc["cases"].items():
        held = sum(c["holds"] for c in case["claims"])
        print(f"  {label:24s} {case['message']}; paper's claims holding: {held}/"
              f"{len(case['claims'])}")  # fmt: skip
    if head["provenance"].get("parameter_set", {}).get("illustrative"):
        print("  NOTE: the headline parameter set is ILLUSTRATIVE (not published coefficients)")


def run_sample_time(args) -> int:
    """Run the sample-time study."""
    _check(args)
    from fahvctl.studies import seed as study
    from fahvctl.studies.report import write_sample_time_study

    try:
        times = [float(v) * 1e-3 for v in args.sample_times_ms.split(",")]
    except ValueError:
        raise InputError(
            f"--sample-times-ms: not a list of numbers: {args.sample_times_ms!r}"
        ) from None
    if not times or any(not T > 0 for T in times):
        raise InputError("--sample-times-ms: every sample time must be positive")
    offsets = {"paper": "none", "calibrated": "trim"}
    variants = [v.strip() for v in args.variants.split(",") if v.strip()]
    for v in variants:
        if v not in offsets:
            raise InputError(f"--variants: unknown variant {v!r} (known: paper, calibrated)")
    cases = []
    for v in variants:
        base = study.seed_case(
            f"{study.model_tag(args.model)}-{v}",
            model=args.model,
            design=args.design,
            t_final=args.t_final,
            prefilter=args.prefilter,
            chain_offset=offsets[v],
        )
        cases += study.sample_time_cases(base, times)
    print(f"fahvctl study sample-time: {len(cases)} runs -> {args.out}", file=sys.stderr)
    results = study.run_cases(cases)
    rows = study.sample_time_table(results)
    command = "fahvctl " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    doc = write_sample_time_study(args.out, results, rows, command)
    print(f"wrote {args.out}/report.md, sample_time.json, sample_time.csv, sample_time.png")
    for r in rows:
        status = "ok" if r["success"] else "diverged"
        extra = (f" RMS e_V {r['rms_e_V']:.3g} ft/s, RMS e_h {r['rms_e_h']:.3g} ft"
                 if r["success"] else "")  # fmt: skip
        cyc = " (chattering)" if r.get("chattering_regime") else ""
        print(f"  {r['variant']:22s} T = {1e3 * r['sample_time_s']:g} ms: {status}{extra}{cyc}")
    for k, v in doc.get("slopes", {}).items():
        print(f"  slope of {k} vs T: {v:.2f}")
    return 0
