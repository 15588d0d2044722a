"""Benchmark: many seed-scenario runs through ``simulate_many``, serial against parallel.

Not a test: it prints its figures and never fails on a slow machine.

Variants of the seed scenario (flexible plant, ``afts-smc``, 200 s at 1 kHz): the fault's
effectiveness E on both channels from 100 s, in ``[0.6, 0.9]``, and the altitude step, in
``[500, 1500]`` ft. Each backend runs the same ``--runs`` variants (median of ``--repeats``
passes); the figure for 1000 runs is extrapolated from the measured rate.

- ``serial``: ``max_workers=1``, one run after the other in this process;
- ``threads x2``: two threads of this process (the compiled loop releases the GIL);
- ``processes x2``: a two-process pool (starts, imports fahvctl and loads the numba cache in
  each worker, then pickles every configuration and result).

    python benchmarks/bench_batch.py [--runs 40] [--repeats 5] [--no-processes]
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))


def configs(n):
    from bench_seed import setup

    from fahvctl.sim.actuators import loss_of_effectiveness
    from fahvctl.sim.references import prefilter_reference

    tp, ctrl, _, _ = setup()
    rng = np.random.default_rng(15)
    out = []
    for _ in range(n):
        e = float(rng.uniform(0.6, 0.9))
        dh = float(rng.uniform(500.0, 1500.0))
        out.append(
            dict(
                plant_params=tp.params,
                controller=ctrl,
                reference=prefilter_reference(
                    7710.0, 85000.0, delta_velocity=100.0, delta_altitude=dh
                ),
                x0=tp.states,
                t_final=200.0,
                actuator=loss_of_effectiveness(tp.params, effectiveness=(e, e), t_fault=100.0),
                record_every=100,
            )
        )
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-processes", action="store_true")
    args = parser.parse_args(argv)

    from fahvctl.sim.engine import simulate_many

    cfgs = configs(args.runs)
    cases = [("serial", 1, "threads"), ("threads x2", 2, "threads")]
    if not args.no_processes:
        cases.append(("processes x2", 2, "processes"))
    simulate_many(cfgs[:2], max_workers=1, progress=False)  # warm-up (caches)
    with open("/proc/loadavg") as fh:
        load = " ".join(fh.read().split()[:3])
    print(f"simulate_many: {args.runs} seed-scenario variants (200 s at 1 kHz each); medians "
          f"of {args.repeats} passes; load average {load}; {os.cpu_count()} CPUs")  # fmt: skip
    medians = {}
    reference = None
    for label, workers, backend in cases:
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            res = simulate_many(cfgs, max_workers=workers, progress=False, backend=backend)
            times.append(time.perf_counter() - t0)
        ok = sum(r.success for r in res)
        if reference is None:
            reference = res
        same = all(np.array_equal(a.states, b.states) for a, b in zip(reference, res, strict=True))
        med = statistics.median(times)
        medians[label] = med
        print(f"  {label:13s} median {med:7.3f} s (min {min(times):.3f}); "
              f"{med / args.runs * 1e3:6.1f} ms per run; 1000 runs ~ {med / args.runs * 1e3:6.1f}"
              f" s; {ok}/{args.runs} completed; states equal to serial: {same}")  # fmt: skip
    for label in medians:
        if label != "serial":
            print(f"  {label} against serial: {medians['serial'] / medians[label]:.2f}x "
                  "(issue target for 2 cores against 1: >= 1.8x)")  # fmt: skip
    print("  issue target: 1000 seed-scenario runs in <= 40 s on the 2-core machine")
    return 0


if __name__ == "__main__":
    sys.exit(main())
