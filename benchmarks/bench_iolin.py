"""Input-output linearization benchmark: the cost of one f, B evaluation.

Prints medians over repeated runs, compared with one plant right-hand side evaluation measured
in the same process. Not a test.

    python benchmarks/bench_iolin.py [--repeats 7] [--calls 20000]
"""

import argparse

import numpy as np
from numba import njit
from timing import per_call  # benchmarks/timing.py, beside this script

from fahvctl import __version__, trim
from fahvctl.model import iolin, physics


@njit(cache=False)
def _loop_iolin(x, vec, out, n):
    acc = 0.0
    for _ in range(n):
        x[0] += 1e-9  # defeat hoisting
        iolin.io_chain_into(x, vec, out)
        acc += out[5]
    return acc


@njit(cache=False)
def _loop_tuple(x, vec, n):
    acc = 0.0
    for _ in range(n):
        x[0] += 1e-9
        chain, fvec, B = iolin.io_chain(x, vec)
        acc += fvec[0] + B[0, 0]
    return acc


@njit(cache=False)
def _loop_rhs(x, u, vec, out, n):
    acc = 0.0
    for _ in range(n):
        x[0] += 1e-9
        physics.rhs_into(x, u, vec, out)
        acc += out[0]
    return acc


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=7)
    ap.add_argument("--calls", type=int, default=20000)
    args = ap.parse_args()
    print(f"fahvctl {__version__}; medians of {args.repeats} repeats")
    tp = trim(7846.4, 85000.0, 0.0, "flexible")
    vec = tp.params.vector
    x = tp.states.copy()
    out = np.empty(11)
    out13 = np.empty(13)
    n = 100000
    rows = {
        "iolin.io_chain_into from Python (dispatch included)": per_call(
            lambda: iolin.io_chain_into(x, vec, out), args.calls, args.repeats
        ),
        "iolin.evaluate (Python wrapper, IOChain object)": per_call(
            lambda: iolin.evaluate(x, tp.params), args.calls // 10, args.repeats
        ),
        "iolin.io_chain_into inside a compiled loop": per_call(
            lambda: _loop_iolin(x.copy(), vec, out, n), 1, args.repeats
        )
        / n,
        "iolin.io_chain (allocates) inside a compiled loop": per_call(
            lambda: _loop_tuple(x.copy(), vec, n), 1, args.repeats
        )
        / n,
        "physics.rhs_into inside a compiled loop (baseline)": per_call(
            lambda: _loop_rhs(x.copy(), tp.inputs.copy(), vec, out13, n), 1, args.repeats
        )
        / n,
    }
    base = rows["physics.rhs_into inside a compiled loop (baseline)"]
    for label, t in rows.items():
        print(f"  {label:55s} {t * 1e6:9.3f} us/call   x{t / base:7.2f} vs rhs")
    per_second = rows["iolin.io_chain_into inside a compiled loop"] * 1e3
    print(f"  at 1 kHz, io_chain_into costs {per_second * 1e3:.3f} ms per simulated second")


if __name__ == "__main__":
    main()
