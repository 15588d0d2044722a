"""Benchmark: a plain-Python controller against the same controller compiled.

Not a test: it prints its figures and never fails on a slow machine.

Run: the seed scenario (``seed-fault``: flexible plant, trim at 7710 ft/s and 85,000 ft,
+100 ft/s and +1000 ft through the prefilter, E = 0.7 on both actuators from 100 s), 200 s at
1 kHz, with the PID on V and h of ``tests/plugins/user_pid.py`` (the one
``notebooks/05-write-a-controller.ipynb`` writes): its update as plain Python (the engine's
Python-level loop) and compiled with ``controller_function`` (the compiled loop). The issue's
target for the plain-Python run is under 10 s.

    python benchmarks/bench_python_controller.py [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests" / "plugins"))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    import fahvctl as fc
    from fahvctl.studies.scenarios import load_scenario

    s = load_scenario("seed-fault")
    p = s.truth_parameters()
    tp = fc.trim(s.velocity, s.altitude, 0.0, p, throw=True)
    ref = s.reference()
    act = s.actuator(p)

    def run(spec):
        ctrl = fc.designs.create(spec, tp)
        t0 = time.perf_counter()
        res = fc.simulate(p, ctrl, ref, x0=tp, t_final=s.t_final, actuator=act)
        return time.perf_counter() - t0, res

    rows = {}
    for spec in ("user_pid:create_compiled", "user_pid:create"):
        run(spec)  # warm-up (compilation, caches)
        times = []
        for _ in range(args.repeats):
            seconds, res = run(spec)
            times.append(seconds)
        rows[spec] = (statistics.median(times), min(times), max(times), res)
    print(f"fahvctl {fc.__version__}; seed scenario, 200 s at 1 kHz, median of {args.repeats}")
    for spec, (med, lo, hi, res) in rows.items():
        per = med / 200_000 * 1e6
        print(f"  {spec:26s} {med:8.3f} s  [{lo:.3f}, {hi:.3f}]  {per:7.2f} us/sample  "
              f"{res.message}")  # fmt: skip
    ratio = rows["user_pid:create"][0] / rows["user_pid:create_compiled"][0]
    print(f"  plain Python / compiled: {ratio:.1f}x (same process)")


if __name__ == "__main__":
    main()
