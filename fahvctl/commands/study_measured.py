"""``fahvctl study measured``: the seed's law on measured signals (docs/sensors.md s4).

Registered under ``fahvctl study`` by :mod:`fahvctl.commands.study`; also provides the
``--no-measured`` switch of ``study seed`` and the hook that adds the measured cases to it.
"""

from __future__ import annotations

import shlex
import sys
import time

from fahvctl.errors import InputError


def register(studies) -> None:
    """Add ``study measured``."""
    from fahvctl.commands import study

    m = studies.add_parser(
        "measured",
        help="the seed's law on estimated derivatives: miss, limit cycle, noise cost, "
        "estimator accuracy",
    )
    study._common(m)
    add_noise_argument(m)
    m.set_defaults(func=run_measured)


def add_noise_argument(p) -> None:
    """``--noise-scales`` (shared by ``study seed`` and ``study measured``)."""
    p.add_argument(
        "--noise-scales",
        default="0,0.001,0.01,0.1,1",
        help="comma-separated factors on the flight sensor noise (docs/sensors.md s2), each "
        "in [0, 1000], or 'none' for no noise sweep (default: 0,0.001,0.01,0.1,1)",
    )


def noise_scales(args) -> tuple[float, ...]:
    """The parsed ``--noise-scales``."""
    text = getattr(args, "noise_scales", "none")
    if text.strip().lower() == "none":
        return ()
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise InputError(f"--noise-scales: not a list of numbers: {text!r}") from None
    if not values or len(values) > 20 or any(not 0.0 <= v <= 1000.0 for v in values):
        raise InputError(f"--noise-scales: {text!r} (allowed: 1 to 20 numbers, each in [0, 1000])")
    return values


def run_measured(args) -> int:
    """Run the paper's law, the two estimator cases and the noise sweep; write the study."""
    from fahvctl.commands import study as cmd
    from fahvctl.studies import measured
    from fahvctl.studies import seed as study
    from fahvctl.studies.outputs import study_folder

    scales = noise_scales(args)
    cmd._check(args)
    base = study.seed_case(
        f"{study.model_tag(args.model)}-paper",
        model=args.model,
        design=args.design,
        t_final=args.t_final,
        sample_time=args.sample_time_ms * 1e-3,
        prefilter=args.prefilter,
    )
    base = cmd._at_operating_point(base, args.operating_point)
    t0 = time.perf_counter()
    n = 1 + len(measured.SOURCES) + 3 * len(scales)
    print(f"fahvctl study measured: {n} runs -> {args.out}", file=sys.stderr)
    head = study.run_cases([base])[0]
    command = "fahvctl " + " ".join(shlex.quote(a) for a in sys.argv[1:])
    with study_folder(args.out, args.overwrite) as tmp:
        (tmp / "report.md").write_text(
            f"# The seed's law on measured signals\n\nCommand: `{command}`\n"
        )
        doc = measured.run_and_write(tmp, head, noise_scales=scales, accuracy=True)
    print(f"wrote {args.out}/report.md, measured.json and figures "
          f"({time.perf_counter() - t0:.1f} s)")  # fmt: skip
    for row in doc["cases"]:
        print(f"  {row['label']:24s} {row['message']}; mean e_V "
              f"{row.get('mean_e_V', float('nan')):.3g} ft/s")  # fmt: skip
    return 0
