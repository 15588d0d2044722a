"""Benchmark: the engine against its floor, piece by piece, and against python-control.

Not a test: it prints its figures, the issue's targets beside them, and never fails on a slow
machine. Every ratio is between two medians measured in this one process.

Cases (200 s of flight at 1 kHz, one RK4 step per sample, medians of ``--repeats`` runs after
a warm-up run):

- **floor**: a bare compiled RK4 loop over the same physics
  (:func:`fahvctl.model.physics.rhs_into`) with constant trim inputs; no reference, controller,
  actuator, checks or recording;
- **zero-cost engine**: ``fahvctl.simulate`` with a controller that writes the trim inputs and
  nothing else (compiled), the seed reference, the healthy actuator;
- **seed**: the seed scenario (flexible plant, the adaptive SMC ``afts-smc`` of
  ``designs/wang2013.toml``, E = 0.7 on both actuators from 100 s);
- **LQR loop**: ``bench_engine.py``'s loop (gain-scheduled LQR, no fault);
- **breakdown**: each piece of a sample timed alone in a compiled loop of 200,000 calls
  (median of ``--repeats``): the plant (four ``rhs_into`` and the RK4 arithmetic: the floor),
  each controller's update called through a function pointer as the engine calls it, the
  reference (one output and four derivatives with its RK4 arithmetic), the actuator (saturation,
  faults, the virtual-input check), the checks (finiteness, envelope, extremes) and the
  recording (a recorded sample, and the 1-in-10 average). The remainder is the engine total
  minus the pieces (loop control, calls, copies);
- **python-control RK45** on the seed loop (``fahvctl.sim.reference_path.reference_response``,
  rtol = atol = 1e-6), once (it takes about 35 s; ``--no-rk45`` skips it);
- **fresh processes** (``--no-cold`` skips them): a cold first compile (``NUMBA_CACHE_DIR``
  pointed at a new empty folder) and then a warm cache, each timing the imports, the first
  seed run and the whole process.

Run::

    python benchmarks/bench_floor.py [--repeats 7] [--no-rk45] [--no-cold]
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from numba import njit

from fahvctl.model.physics import rhs_into

sys.path.insert(0, str(Path(__file__).resolve().parent))

T_FINAL = 200.0
SAMPLE_TIME = 1e-3
N_SAMPLES = int(round(T_FINAL / SAMPLE_TIME))

TARGETS = {
    "seed": "<= 0.08 s",
    "lqr": "<= 0.05 s",
    "zero/floor": "<= 1.3x",
    "seed/floor": "<= 2.5x",
    "rk45/seed": ">= 300x",
    "cold": "<= 5 s (first compile)",
    "warm": "<= 1.2 s (fresh process to first seed result)",
}


# --- the floor: same physics, constant inputs, no engine machinery --------------------------


# Not cached: numba's cache would not notice a change of the physics compiled into it (the
# engine guards against that with fahvctl.jitcache; a benchmark baseline must never be stale).
@njit
def floor_loop(x0, u, p, n, h):
    """``n`` RK4 steps of ``rhs_into`` with the input ``u`` held; returns the final state."""
    x = x0.copy()
    k1 = np.empty(13)
    k2 = np.empty(13)
    k3 = np.empty(13)
    k4 = np.empty(13)
    xs = np.empty(13)
    for _ in range(n):
        rhs_into(x, u, p, k1)
        for i in range(13):
            xs[i] = x[i] + 0.5 * h * k1[i]
        rhs_into(xs, u, p, k2)
        for i in range(13):
            xs[i] = x[i] + 0.5 * h * k2[i]
        rhs_into(xs, u, p, k3)
        for i in range(13):
            xs[i] = x[i] + h * k3[i]
        rhs_into(xs, u, p, k4)
        for i in range(13):
            x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
    return x


# --- a zero-cost controller ----------------------------------------------------------------


def _hold_trim_py(t, x, y, r, params, dx, out):
    out[0] = params[0]
    out[1] = params[1]


def zero_cost_controller(tp):
    from fahvctl.sim.controllers import Controller, controller_function

    return Controller(
        name="hold-trim",
        update=controller_function(_hold_trim_py),
        params=np.array(tp.inputs),
        z0=np.zeros(0),
        state_names=(),
        provenance={"design": "benchmarks/bench_floor.py: constant trim inputs"},
    )


# --- setup ---------------------------------------------------------------------------------


def seed_setup():
    from bench_seed import setup

    return setup()


def lqr_setup():
    from bench_engine import _setup

    return _setup()


def timed(fn, repeats):
    fn()  # warm-up
    times = []
    out = None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, out


_FRESH = r"""
import time
t0 = time.perf_counter()
import fahvctl as fc
from fahvctl.sim.actuators import loss_of_effectiveness
from fahvctl.sim.references import prefilter_reference
t_import = time.perf_counter() - t0
tp = fc.trim(7710.0, 85000.0, 0.0, "flexible", throw=True)
ctrl = fc.designs.create("afts-smc", tp)
ref = prefilter_reference(7710.0, 85000.0, delta_velocity=100.0, delta_altitude=1000.0)
act = loss_of_effectiveness(tp.params, effectiveness=(0.7, 0.7), t_fault=100.0)
t1 = time.perf_counter()
res = fc.simulate(tp.params, ctrl, ref, x0=tp, t_final=200.0, actuator=act)
t_sim = time.perf_counter() - t1
assert res.success, res.message
import sys
heavy = [m for m in ("control", "matplotlib", "cvxpy", "pandas", "scipy") if m in sys.modules]
print(f"{t_import:.3f} {t1 - t0:.3f} {t_sim:.3f} {time.perf_counter() - t0:.3f} "
      + (",".join(heavy) or "-"))
"""


def fresh_process(cache_dir: str) -> tuple[float, float, float, float, float, str]:
    """Run the first-result script in a new interpreter; returns the process wall time, the
    import time, the time to the run's start, the run, the in-process total and the heavy
    modules that were imported."""
    env = {**os.environ, "NUMBA_CACHE_DIR": cache_dir}
    t0 = time.perf_counter()
    out = subprocess.run(
        [sys.executable, "-c", _FRESH], capture_output=True, text=True, env=env, check=True
    )
    wall = time.perf_counter() - t0
    fields = out.stdout.split()
    return (wall, *(float(v) for v in fields[:4]), fields[4])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=7, help="timed runs per case (>= 5)")
    parser.add_argument("--no-rk45", action="store_true", help="skip python-control RK45")
    parser.add_argument("--no-breakdown", action="store_true", help="skip the breakdown")
    parser.add_argument("--no-cold", action="store_true", help="skip the fresh processes")
    args = parser.parse_args(argv)
    reps = max(args.repeats, 5)

    import fahvctl as fc
    from fahvctl.sim.engine import simulate

    tp, smc, ref, act = seed_setup()
    tp_lqr, lqr, ref_lqr = lqr_setup()
    zero = zero_cost_controller(tp)
    pp = np.array(tp.params.vector)
    x0 = np.array(tp.states)
    u0 = np.array(tp.inputs)

    with open("/proc/loadavg") as fh:
        load = " ".join(fh.read().split()[:3])
    print(f"fahvctl {fc.__version__}; {T_FINAL:g} s at {1 / SAMPLE_TIME:g} Hz; medians of "
          f"{reps} runs; load average {load}; {os.cpu_count()} CPUs")  # fmt: skip

    t_floor, all_floor, _ = timed(lambda: floor_loop(x0, u0, pp, N_SAMPLES, SAMPLE_TIME), reps)
    t_zero, all_zero, r_zero = timed(
        lambda: simulate(tp.params, zero, ref, x0=tp, t_final=T_FINAL), reps
    )
    t_seed, all_seed, r_seed = timed(
        lambda: simulate(tp.params, smc, ref, x0=tp, t_final=T_FINAL, actuator=act), reps
    )
    t_lqr, all_lqr, r_lqr = timed(
        lambda: simulate(tp_lqr.params, lqr, ref_lqr, x0=tp_lqr, t_final=T_FINAL), reps
    )
    for label, res in (("zero-cost", r_zero), ("seed", r_seed), ("lqr", r_lqr)):
        if not res.success:
            print(f"  WARNING: {label} run did not complete: {res.message}")

    ns = 1e9 / N_SAMPLES
    print(f"\n  {'case':34s} {'median s':>9s} {'min s':>8s} {'ns/sample':>10s} {'x floor':>8s}"
          "  target")  # fmt: skip
    rows = (
        ("floor (bare RK4, constant inputs)", all_floor, ""),
        ("engine, zero-cost controller", all_zero, f"{TARGETS['zero/floor']} floor"),
        ("seed (afts-smc, E = 0.7 at 100 s)", all_seed,
         f"{TARGETS['seed']}, {TARGETS['seed/floor']} floor"),
        ("LQR loop", all_lqr, TARGETS["lqr"]),
    )  # fmt: skip
    for label, times, target in rows:
        t = statistics.median(times)
        print(f"  {label:34s} {t:9.4f} {min(times):8.4f} {t * ns:10.0f} {t / t_floor:7.2f}x"
              f"  {target}")  # fmt: skip
    fl = min(all_floor)
    print(
        f"  (x floor is median / median; min / min: zero-cost {min(all_zero) / fl:.2f}x, "
        f"seed {min(all_seed) / fl:.2f}x, LQR {min(all_lqr) / fl:.2f}x)"
    )
    print(f"  (seed runs: {', '.join(f'{t:.4f}' for t in all_seed)})")

    if not args.no_breakdown:
        breakdown(args, reps, tp, smc, lqr, zero, ref, act, t_floor, t_zero, t_seed, t_lqr)

    if not args.no_rk45:
        from fahvctl.sim.reference_path import reference_response

        t0 = time.perf_counter()
        res_ct = reference_response(
            tp.params, smc, ref, x0=tp, t_final=T_FINAL, actuator=act, method="RK45",
            rtol=1e-6, atol=1e-6,
        )  # fmt: skip
        t_ct = time.perf_counter() - t0
        print(f"\n  python-control RK45 (rtol = atol = 1e-6), seed loop: {t_ct:.2f} s (1 run), "
              f"x{t_ct / t_seed:.0f} the seed run; target {TARGETS['rk45/seed']}"
              f"{'' if res_ct.success else '; FAILED: ' + res_ct.message}")  # fmt: skip

    if not args.no_cold:
        print("\n  fresh processes (import fahvctl, trim, afts-smc, first 200-s seed run):")
        with tempfile.TemporaryDirectory() as cache:
            for label, target in (("cold cache", "cold"), ("warm cache", "warm")):
                wall, t_imp, t_start, t_sim, total, heavy = fresh_process(cache)
                print(
                    f"  {label:10s} process {wall:6.2f} s; imports {t_imp:5.2f} s, to the run "
                    f"{t_start:5.2f} s, first run {t_sim:6.3f} s, to first result "
                    f"{total:5.2f} s; heavy modules: {heavy}; target {TARGETS[target]}"
                )
    return 0


def breakdown(args, reps, tp, smc, lqr, zero, ref, act, t_floor, t_zero, t_seed, t_lqr):
    """Per-sample cost of each piece (see the module docstring)."""
    from bench_pieces import piece_times

    pieces = piece_times(tp, smc, lqr, zero, ref, act, N_SAMPLES, reps)
    ns = 1e9 / N_SAMPLES
    print("\n  per-sample breakdown, ns (each piece alone in a compiled loop of "
          f"{N_SAMPLES} calls; medians of {reps}):")  # fmt: skip
    plant = t_floor * ns
    print(f"  {'plant (4 x rhs_into + RK4, the floor)':44s} {plant:7.0f}")
    for name, value in pieces.items():
        print(f"  {name:44s} {value:7.0f}")
    common = (
        plant
        + pieces["reference (output + RK4 step)"]
        + pieces["checks (finite, envelope, extremes)"]
        + pieces["recording (1 in 10, average)"]
    )
    for label, total, ctrl_key, act_key in (
        ("zero-cost", t_zero, "controller: hold trim", "actuator: healthy"),
        ("seed", t_seed, "controller: afts-smc", "actuator: seed fault"),
        ("LQR", t_lqr, "controller: lqr", "actuator: healthy"),
    ):
        sum_pieces = common + pieces[ctrl_key] + pieces[act_key]
        print(f"  {label:9s} engine {total * ns:6.0f} = pieces {sum_pieces:6.0f} + remainder "
              f"(loop, calls, copies) {total * ns - sum_pieces:6.0f}")  # fmt: skip


if __name__ == "__main__":
    sys.exit(main())
