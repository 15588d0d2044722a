"""Benchmark: many seed-scenario runs through the batch path, 2 cores against 1.

Not a test: it prints its figures and never fails on a slow machine.

Variants of the seed scenario (flexible plant, ``afts-smc`` of ``designs/wang2013.toml``,
200 s at 1 kHz): the fault's effectiveness E on both channels from 100 s, in ``[0.6, 0.9]``,
and the altitude step, in ``[500, 1500]`` ft (random, seed 15).

- **1000 runs** (``--runs``): one :func:`fahvctl.simulate_batch` call, metrics only, on
  ``--workers`` threads (default: every CPU), once (it is the issue's figure);
- **2 cores against 1** (``--scaling-runs`` runs, median of ``--repeats`` passes): the same
  call on 1 thread and on 2 threads, in this process, and their ratio;
- with ``--many``, :func:`fahvctl.simulate_many`'s thread backend on the scaling runs too (it
  keeps every run's decimated history and builds a result per run).

The load average is printed beside the figures: other work on the machine slows them. The CPU
time of the process (every thread) is printed beside the wall time: on a loaded machine it
shows what the runs cost when they have the cores.

    python benchmarks/bench_batch.py [--runs 1000] [--scaling-runs 40] [--repeats 3] [--many]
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


def variants(tp, n):
    from fahvctl.sim.actuators import loss_of_effectiveness
    from fahvctl.sim.batch import Variant
    from fahvctl.sim.references import prefilter_reference

    rng = np.random.default_rng(15)
    out = []
    for _ in range(n):
        e = float(rng.uniform(0.6, 0.9))
        dh = float(rng.uniform(500.0, 1500.0))
        out.append(
            Variant(
                label=f"E={e:.3f} dh={dh:.0f}",
                reference=prefilter_reference(
                    7710.0, 85000.0, delta_velocity=100.0, delta_altitude=dh
                ),
                actuator=loss_of_effectiveness(tp.params, effectiveness=(e, e), t_fault=100.0),
            )
        )
    return out


def load() -> str:
    with open("/proc/loadavg") as fh:
        return " ".join(fh.read().split()[:3])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=int, default=1000)
    parser.add_argument("--workers", type=int, default=None)
    parser.add_argument("--scaling-runs", type=int, default=40)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--many", action="store_true", help="also time simulate_many")
    args = parser.parse_args(argv)

    from bench_seed import setup

    from fahvctl.sim.batch import simulate_batch

    tp, ctrl, ref, _ = setup()

    def batch(vs, workers):
        return simulate_batch(
            tp.params, ctrl, ref, vs, x0=tp, t_final=200.0, max_workers=workers, progress=False
        )

    batch(variants(tp, 2), 1)  # warm-up (compile or load the cache)
    print(f"simulate_batch: seed-scenario variants, 200 s at 1 kHz each; {os.cpu_count()} CPUs")
    scaling = variants(tp, args.scaling_runs)
    medians = {}
    finals = {}
    for workers in (1, 2):
        times, cpu = [], []
        for _ in range(args.repeats):
            t0, c0 = time.perf_counter(), time.process_time()
            res = batch(scaling, workers)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        medians[workers] = statistics.median(times)
        finals[workers] = res.final["states"]
        print(f"  {args.scaling_runs} runs, {workers} thread(s): median {medians[workers]:.2f} s "
              f"(min {min(times):.2f}; {medians[workers] / args.scaling_runs * 1e3:.0f} ms per "
              f"run; CPU {statistics.median(cpu) / args.scaling_runs * 1e3:.0f} ms per run; "
              f"{args.repeats} passes; load average {load()})")  # fmt: skip
    same = np.array_equal(finals[1], finals[2])
    print(f"  2 threads against 1: {medians[1] / medians[2]:.2f}x (issue target >= 1.8x); "
          f"final states equal: {same}")  # fmt: skip
    if args.many:
        from fahvctl.sim.engine import simulate_many

        configs = [dict(c, record_every=100) for c in res.configs]
        times = []
        for _ in range(args.repeats):
            t0 = time.perf_counter()
            simulate_many(configs, max_workers=2, progress=False, backend="threads")
            times.append(time.perf_counter() - t0)
        print(f"  simulate_many, threads x2, same runs: median {statistics.median(times):.2f} s "
              f"(min {min(times):.2f})")  # fmt: skip
    if args.runs:
        big = variants(tp, args.runs)
        before = load()
        t0, c0 = time.perf_counter(), time.process_time()
        res = batch(big, args.workers)
        wall = time.perf_counter() - t0
        cpu = time.process_time() - c0
        print(f"  {args.runs} runs, {res.provenance['threads']} threads, one pass: {wall:.1f} s "
              f"({wall / args.runs * 1e3:.1f} ms per run; CPU {cpu:.1f} s over the threads, "
              f"{cpu / args.runs * 1e3:.1f} ms per run; {int(res.success.sum())}/{args.runs} "
              f"completed; load average {before} before, {load()} after; issue target "
              "<= 40 s)")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
