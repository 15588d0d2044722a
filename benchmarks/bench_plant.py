"""Plant benchmark: trim time and the cost of one right-hand-side evaluation.

Prints medians over repeated runs, and the ratio of each case to the direct compiled call
measured in the same process. Not a test.

    python benchmarks/bench_plant.py [--repeats 7] [--calls 20000]
"""

import argparse
import statistics
import time

import numpy as np
from numba import njit
from timing import per_call  # benchmarks/timing.py, beside this script

from fahvctl import __version__, plant_system, trim
from fahvctl.model import physics


@njit(cache=False)
def _loop(x, u, vec, out, n):
    acc = 0.0
    for _ in range(n):
        x[0] += 1e-9  # defeat hoisting
        physics.rhs_into(x, u, vec, out)
        acc += out[0]
    return acc


def bench_model(name, repeats, calls):
    """Print the trim and RHS timings for one parameter set."""
    t0 = time.perf_counter()
    tp = trim(7846.4, 85000.0, 0.0, name)
    first = time.perf_counter() - t0
    trims = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        trim(7846.4, 85000.0, 0.0, tp.params)
        trims.append(time.perf_counter() - t0)
    print(
        f"\n[{name}] trim at Mach 8, 85 kft: first call {first * 1e3:.1f} ms "
        f"(includes loading compiled code), median {statistics.median(trims) * 1e3:.2f} ms"
    )
    vec = tp.params.vector
    x = tp.states.copy()
    u = tp.inputs.copy()
    out = np.empty(13)
    sys = plant_system(tp.params)
    n_inner = 100000
    cases = {
        "physics.rhs_into (compiled, no allocation)": lambda: physics.rhs_into(x, u, vec, out),
        "physics.rhs (compiled, allocates)": lambda: physics.rhs(x, u, vec),
        "ct.NonlinearIOSystem.dynamics": lambda: sys.dynamics(0.0, x, u),
        "ct.NonlinearIOSystem._rhs (simulator's path)": lambda: sys._rhs(0.0, x, u),
        "ct.NonlinearIOSystem.output": lambda: sys.output(0.0, x, u),
    }
    base = None
    for label, fn in cases.items():
        t = per_call(fn, calls, repeats)
        base = base or t
        print(f"  {label:58s} {t * 1e6:8.3f} us/call   x{t / base:6.2f}")
    xl = x.copy()
    t = per_call(lambda: _loop(xl, u, vec, out, n_inner), 1, repeats) / n_inner
    label = "physics.rhs_into inside a compiled loop (per evaluation)"
    print(f"  {label:58s} {t * 1e6:8.3f} us/call   x{t / base:6.2f}")


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--calls", type=int, default=20000)
    args = ap.parse_args()
    print(f"fahvctl {__version__}; medians of {args.repeats} repeats; ratios vs the first row")
    for name in ("parker2007-rigid", "flexible"):
        bench_model(name, args.repeats, args.calls)


if __name__ == "__main__":
    main()
