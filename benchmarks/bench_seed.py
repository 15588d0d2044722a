"""Benchmark: the full seed scenario on the fast engine, with the python-control path beside it.

Not a test: it prints its figures and never fails on a slow machine.

Scenario: ``fahvctl study seed``'s headline case. Flexible plant, trim at 7710 ft/s and
85,000 ft, +100 ft/s and +1000 ft through the second-order prefilter, E1 = E2 = 0.7 from
t = 100 s on the physical actuators, the adaptive finite-time SMC of ``designs/wang2013.toml``,
200 s of flight.

Cases, in this process:

- ``fahvctl.simulate``, 1 kHz sampled controller (ZOH), one RK4 step per sample: median of
  ``--repeats`` runs after a warm-up;
- ``control.input_output_response`` of the same loop interconnected by signal name, with a
  continuous controller, Radau and RK45 at rtol = atol = 1e-6 (``--ct-repeats`` runs each;
  RK45 is slow: the elastic modes make it stability-limited).

It also prints how far the two paths' V and h are apart (the sampled controller differs
from the continuous one by O(T)).

    python benchmarks/bench_seed.py [--repeats 5] [--ct-repeats 1] [--no-rk45]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np


def setup():
    from fahvctl import trim
    from fahvctl.designs.smc import smc_controller
    from fahvctl.sim.actuators import loss_of_effectiveness
    from fahvctl.sim.references import prefilter_reference

    tp = trim(7710.0, 85000.0, 0.0, "flexible", throw=True)
    ctrl = smc_controller("wang2013", tp)
    ref = prefilter_reference(7710.0, 85000.0, delta_velocity=100.0, delta_altitude=1000.0)
    act = loss_of_effectiveness(tp.params, effectiveness=(0.7, 0.7), t_fault=100.0)
    return tp, ctrl, ref, act


def timed(fn, repeats):
    times, out = [], None
    for _ in range(repeats):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ct-repeats", type=int, default=1)
    ap.add_argument("--no-rk45", action="store_true", help="skip the (slow) RK45 ct path")
    ap.add_argument("--t-final", type=float, default=200.0)
    args = ap.parse_args()

    from fahvctl import __version__
    from fahvctl.sim.engine import simulate
    from fahvctl.sim.reference_path import reference_response

    tp, ctrl, ref, act = setup()
    T = args.t_final

    def fast():
        return simulate(tp.params, ctrl, ref, x0=tp, t_final=T, actuator=act)

    fast()  # warm-up (loads or compiles the cached code)
    t_fast, all_fast, res_fast = timed(fast, args.repeats)
    print(f"fahvctl {__version__}; seed scenario, {T:g} s of flight; {res_fast.message}")
    print(f"fast engine, 1 kHz, RK4 x1: median {t_fast:.3f} s over {args.repeats} runs "
          f"(all: {', '.join(f'{t:.3f}' for t in all_fast)})")  # fmt: skip
    methods = ["Radau"] + ([] if args.no_rk45 else ["RK45"])
    for method in methods:

        def ct_run(method=method):
            return reference_response(
                tp.params, ctrl, ref, x0=tp, t_final=T, actuator=act, method=method,
                rtol=1e-6, atol=1e-6,
            )  # fmt: skip

        t_ct, all_ct, res_ct = timed(ct_run, args.ct_repeats)
        ok = res_ct.success
        line = (f"python-control {method:5s} rtol=atol=1e-6: median {t_ct:.2f} s over "
                f"{args.ct_repeats} run(s), x{t_ct / t_fast:.0f} the fast engine")  # fmt: skip
        if ok:
            tt = res_ct.time
            dv = np.max(np.abs(np.interp(tt, res_fast.time, res_fast["V"]) - res_ct["V"]))
            dh = np.max(np.abs(np.interp(tt, res_fast.time, res_fast["h"]) - res_ct["h"]))
            line += f"; max |dV| = {dv:.3g} ft/s, max |dh| = {dh:.3g} ft vs the fast path"
        else:
            line += f"; FAILED: {res_ct.message}"
        print(line)


if __name__ == "__main__":
    main()
