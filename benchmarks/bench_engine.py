"""Benchmark: the sampled-data engine against python-control on the same closed loop.

Not a test: it prints its figures and never fails on a slow machine.

Loop: the flexible FAHV plant (13 states, three bending modes), the LQR with integral action
gain-scheduled on dynamic pressure (the registry's ``"lqr"`` with
``schedule_dynamic_pressure=True, anti_windup=False``, mildly nonlinear), the seed's
second-order prefilter for a +100 ft/s, +1000 ft maneuver, saturation at
the parameter set's input limits. 200 s of flight.

Cases, all in this process:

- ``fahvctl.simulate`` at a 1 kHz control rate, one RK4 step per sample;
- ``control.input_output_response`` (interconnect by name, continuous controller) with RK45
  and with Radau, at scipy's default tolerances (rtol 1e-3, atol 1e-6);

then, in fresh subprocesses, the cold start (first compile, ``NUMBA_CACHE_DIR`` pointed at a
new empty directory) and the time to the first result with a warm cache.

Run::

    python benchmarks/bench_engine.py            # >= 5 timed runs of every case
    python benchmarks/bench_engine.py --quick    # 5 fast-path runs, 1 run of each ct case
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time

T_FINAL = 200.0

_FIRST_RESULT = r"""
import time
t0 = time.perf_counter()
from fahvctl import trim
from fahvctl import designs
from fahvctl.sim.references import prefilter_reference
from fahvctl.sim.engine import simulate
t_import = time.perf_counter() - t0
tp = trim(7846.4, 85000.0, 0.0, "flexible", throw=True)
ctrl = designs.create("lqr", tp, schedule_dynamic_pressure=True, anti_windup=False)
ref = prefilter_reference(tp.velocity, tp.altitude, delta_velocity=100.0, delta_altitude=1000.0)
t1 = time.perf_counter()
res = simulate(tp.params, ctrl, ref, x0=tp, t_final=%r)
t_sim = time.perf_counter() - t1
assert res.success, res.message
print(f"{t_import:.3f} {t_sim:.3f} {time.perf_counter() - t0:.3f}")
"""


def _setup():
    from fahvctl import designs, trim
    from fahvctl.sim.references import prefilter_reference

    tp = trim(7846.4, 85000.0, 0.0, "flexible", throw=True)
    ctrl = designs.create("lqr", tp, schedule_dynamic_pressure=True, anti_windup=False)
    ref = prefilter_reference(
        tp.velocity, tp.altitude, delta_velocity=100.0, delta_altitude=1000.0
    )
    return tp, ctrl, ref


def _timed(fn, repeats):
    times, result = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return times, result


def _fresh_process(env_extra: dict) -> tuple[float, float, float, float]:
    env = dict(os.environ)
    env.update(env_extra)
    start = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _FIRST_RESULT % T_FINAL],
        capture_output=True,
        text=True,
        env=env,
        check=True,
    )
    wall = time.perf_counter() - start
    t_import, t_sim, t_total = (float(v) for v in out.stdout.split())
    return wall, t_import, t_sim, t_total


def main(argv=None) -> int:
    """Run the benchmark and print its figures."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="one run of each ct case")
    parser.add_argument("--repeats", type=int, default=5, help="timed runs per case (>= 5)")
    args = parser.parse_args(argv)
    repeats = max(args.repeats, 5)
    ct_repeats = 1 if args.quick else repeats

    import numpy as np

    from fahvctl.sim.engine import simulate
    from fahvctl.sim.reference_path import reference_response

    tp, ctrl, ref = _setup()
    print(f"fahvctl engine benchmark: {T_FINAL:.0f} s closed loop, flexible plant, {ctrl.name}")
    print(f"  mode: {'--quick' if args.quick else 'full'}; fast path {repeats} runs, "
          f"ct paths {ct_repeats} run(s) each, after one warm-up run")  # fmt: skip

    def fast():
        return simulate(tp.params, ctrl, ref, x0=tp, t_final=T_FINAL, sample_time=1e-3)

    def ct_run(method):
        return reference_response(
            tp.params, ctrl, ref, x0=tp, t_final=T_FINAL, method=method,
            rtol=1e-3, atol=1e-6, output_interval=0.01,
        )  # fmt: skip

    fast()  # warm-up (loads or compiles the cache)
    t_fast, res_fast = _timed(fast, repeats)
    rows = [("fahvctl.simulate, 1 kHz, RK4 x1", t_fast, res_fast)]
    for method in ("RK45", "Radau"):
        reference_response(tp.params, ctrl, ref, x0=tp, t_final=1.0, method=method)  # warm-up
        times, res = _timed(lambda m=method: ct_run(m), ct_repeats)
        rows.append((f"ct.input_output_response, {method}", times, res))

    med_fast = statistics.median(t_fast)
    head = f"{'case':36s} {'median s':>9s} {'min s':>8s} {'runs':>4s} {'vs fast':>8s}"
    print(f"\n  {head}  {'max|dV| ft/s':>12s} {'max|dh| ft':>10s}  saturated s (Phi_c, delta_e)")
    for label, times, res in rows:
        med = statistics.median(times)
        sub = np.linspace(0, res_fast.time.size - 1, 201).astype(int)
        tq = res_fast.time[sub]
        dv = np.max(np.abs(np.interp(tq, res.time, res["V"]) - res_fast["V"][sub]))
        dh = np.max(np.abs(np.interp(tq, res.time, res["h"]) - res_fast["h"][sub]))
        sat = res.saturated_time
        sat_txt = f"({sat['Phi_c']:.3f}, {sat['delta_e']:.3f})" if sat else "(n/a)"
        print(f"  {label:36s} {med:9.3f} {min(times):8.3f} {len(times):4d} "
              f"{med / med_fast:7.0f}x  {dv:12.2e} {dh:10.2e}  {sat_txt}"
              f"{'' if res.success else '  FAILED: ' + res.message}")  # fmt: skip
    print(
        f"  (fast path: {1e9 * med_fast / (T_FINAL / 1e-3):.0f} ns per sample; "
        "dV, dh: python-control minus fast path, at 201 instants)"
    )

    print("\n  fresh processes (import + trim + design + 200-s run):")
    with tempfile.TemporaryDirectory() as cache:
        cold = _fresh_process({"NUMBA_CACHE_DIR": cache})
        warm = _fresh_process({"NUMBA_CACHE_DIR": cache})
    for label, (wall, t_import, t_sim, t_total) in (("cold cache", cold), ("warm cache", warm)):
        print(f"  {label:12s} process wall {wall:6.2f} s; in-process: imports {t_import:5.2f} s"
              f", first 200-s run {t_sim:5.3f} s, to first result {t_total:5.2f} s")  # fmt: skip
    return 0


if __name__ == "__main__":
    sys.exit(main())
