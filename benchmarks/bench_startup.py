"""Benchmark: start-up, the first seed-run result of a fresh process, and the cold compile.

Not a test: it prints its figures, the issue's targets beside them, and never fails on a slow
machine. Every figure comes from new interpreters (``subprocess``), so nothing is already
imported or compiled; on a shared machine the wall times vary with the load (printed first),
and the CPU times (the process's own user + system time) vary less.

Cases:

- **first result, warm cache**: a fresh process imports fahvctl, trims at 7710 ft/s and
  85,000 ft, builds ``afts-smc`` from the registry, the seed reference and fault, runs the
  200-s seed scenario and summarizes it (median of ``--repeats`` processes after a warm-up
  process that fills the cache); it also lists which heavy modules that path imported;
- **cold compile**: the same process with ``NUMBA_CACHE_DIR`` pointed at a new empty folder
  (``--cold-repeats`` processes, each with its own empty folder), split by stage, with the
  compile CPU time of each stage and the functions whose compilation took longest (CPU time of
  each ``Dispatcher.compile``, exclusive and inclusive of the compiles it triggered), and any
  function compiled for more than one signature (each a whole second compile);
  ``--no-compile-profile`` leaves the per-function timing out;
- **cache loads**: how many compiled functions a warm process loads from the cache on the way
  to its first result (``NUMBA_DEBUG_CACHE``; each is an index read, an unpickle and a link);
- **command line**: ``fahvctl --help``, ``fahvctl designs`` and ``fahvctl study seed --help``
  from a fresh interpreter;
- **imports**: each heavy module imported alone in a fresh interpreter.

Run::

    python benchmarks/bench_startup.py [--repeats 5] [--cold-repeats 1] [--no-compile-profile]

The machine these figures come from may be shared with other work: compare the CPU times, and
two versions only when measured one after the other in the same conditions.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
import time

TARGETS = {"first": "<= 1.2 s", "cold": "<= 5 s"}
HEAVY = ("control", "matplotlib", "cvxpy", "pandas", "scipy", "numba")
IMPORTS = (
    "numpy",
    "numba",
    "scipy.optimize",
    "control",
    "matplotlib.pyplot",
    "cvxpy",
    "pandas",
    "fahvctl",
    "fahvctl.model.trim",
    "fahvctl.sim.engine",
)

_FIRST = r"""
import json, os, sys, time
HEAVY = sys.argv[1].split(",")
clock = time.perf_counter
marks = [("start", clock(), time.process_time())]
NEXT = {"import": "trim", "trim": "design", "design": "engine", "engine": "run"}
def mark(name):
    marks.append((name, clock(), time.process_time()))
    stage[0] = NEXT.get(name, name)
rows = []
stage = ["import"]
if os.environ.get("BENCH_COMPILE_PROFILE"):
    import numba.core.dispatcher as _d
    _compile, _stack = _d.Dispatcher.compile, []
    def _timed(self, sig):
        t0 = time.process_time()
        _stack.append(0.0)
        try:
            return _compile(self, sig)
        finally:
            dt = time.process_time() - t0
            child = _stack.pop()
            if _stack:
                _stack[-1] += dt
            f = self.py_func
            rows.append(
                (f"{f.__module__}.{f.__qualname__}", dt - child, dt, str(sig)[:70], stage[0])
            )
    _d.Dispatcher.compile = _timed
import fahvctl as fc
from fahvctl.sim.actuators import loss_of_effectiveness
from fahvctl.sim.metrics import summarize
from fahvctl.sim.references import prefilter_reference
mark("import")
tp = fc.trim(7710.0, 85000.0, 0.0, "flexible", throw=True)
mark("trim")
ctrl = fc.designs.create("afts-smc", tp)
ref = prefilter_reference(7710.0, 85000.0, delta_velocity=100.0, delta_altitude=1000.0)
act = loss_of_effectiveness(tp.params, effectiveness=(0.7, 0.7), t_fault=100.0)
mark("design")
import fahvctl.sim.engine
mark("engine")
res = fc.simulate(tp.params, ctrl, ref, x0=tp, t_final=200.0, actuator=act)
summary = summarize(res)
mark("run")
assert res.success, res.message
stages = {b[0]: (b[1] - a[1], b[2] - a[2]) for a, b in zip(marks, marks[1:])}
print(json.dumps({
    "total": marks[-1][1] - marks[0][1],
    "cpu": marks[-1][2] - marks[0][2],
    "stages": stages,
    "heavy": [m for m in HEAVY if m in sys.modules],
    "compiles": len(rows),
    "profile": sorted(rows, key=lambda r: -r[1])[:12],
    "by_stage": {s: sum(r[1] for r in rows if r[4] == s) for s in stages},
    "twice": sorted({r[0] for r in rows if r[2] > 0.005 and
                     sum(1 for q in rows if q[0] == r[0] and q[2] > 0.005) > 1}),
}))
"""


def _run(code: str, env=None, args=()) -> tuple[float, float, str]:
    """Run ``python -c code`` in a fresh interpreter: ``(wall s, CPU s, stdout)``."""
    before = os.times()
    t0 = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-c", code, *args],
        capture_output=True,
        text=True,
        env={**os.environ, **(env or {})},
        check=False,
    )
    wall = time.perf_counter() - t0
    after = os.times()
    if done.returncode != 0:
        raise SystemExit(f"fresh process failed:\n{done.stderr}")
    cpu = (after.children_user - before.children_user) + (
        after.children_system - before.children_system
    )
    return wall, cpu, done.stdout


def _first(cache_dir: str, profile: bool = False) -> tuple[float, float, dict]:
    env = {"NUMBA_CACHE_DIR": cache_dir, "BENCH_COMPILE_PROFILE": "1" if profile else ""}
    wall, cpu, out = _run(_FIRST, env, args=[",".join(HEAVY)])
    return wall, cpu, json.loads(out.strip().splitlines()[-1])


def _median(values):
    return statistics.median(values)


def _stages(doc: dict) -> str:
    return ", ".join(f"{k} {w:.2f}/{c:.2f}" for k, (w, c) in doc["stages"].items())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="warm processes (median)")
    parser.add_argument("--cold-repeats", type=int, default=1, help="cold-compile processes")
    parser.add_argument(
        "--no-compile-profile",
        dest="compile_profile",
        action="store_false",
        help="leave out the per-function compile timing (cold)",
    )
    parser.add_argument(
        "--compile-profile", action="store_true", help="(the default) list the slowest compiles"
    )
    args = parser.parse_args(argv)
    from fahvctl import __version__

    print(
        f"fahvctl {__version__}; fresh processes; load average "
        + " ".join(f"{v:.2f}" for v in os.getloadavg())
        + f"; {os.cpu_count()} CPUs; wall/CPU seconds (a loaded machine inflates the wall time)"
    )

    # --- first result with a warm cache -------------------------------------------------
    with tempfile.TemporaryDirectory() as cache:
        _first(cache)  # fills the cache
        runs = [_first(cache) for _ in range(args.repeats)]
    totals = [r[2]["total"] for r in runs]
    print(
        f"\n  first seed-run result, warm cache: median {_median(totals):.3f} s in the process "
        f"(process wall {_median([r[0] for r in runs]):.3f} s, CPU "
        f"{_median([r[1] for r in runs]):.3f} s; {args.repeats} processes; all: "
        + ", ".join(f"{t:.3f}" for t in totals)
        + f"); target {TARGETS['first']}"
    )
    doc = runs[len(runs) // 2][2]
    print(f"    stages (wall/CPU s): {_stages(doc)}")
    heavy = ", ".join(doc["heavy"]) or "none"
    print(f"    heavy modules imported: {heavy} (of {', '.join(HEAVY)})")
    with tempfile.TemporaryDirectory() as cache:
        _first(cache)
        _, _, out = _run(
            _FIRST, {"NUMBA_CACHE_DIR": cache, "NUMBA_DEBUG_CACHE": "1"}, [",".join(HEAVY)]
        )
    loaded = sorted(
        line.rsplit("/", 1)[-1].split("-")[0] for line in out.splitlines() if "data loaded" in line
    )
    print(f"    compiled functions loaded from the cache: {len(loaded)} ({', '.join(loaded)})")

    # --- cold compile ----------------------------------------------------------------------
    for i in range(args.cold_repeats):
        with tempfile.TemporaryDirectory() as cache:
            wall, cpu, doc = _first(cache, profile=args.compile_profile)
        print(
            f"\n  cold compile (empty NUMBA_CACHE_DIR), process {i + 1}: first result "
            f"{doc['total']:.2f} s wall, {doc['cpu']:.2f} s CPU in the process (process wall "
            f"{wall:.2f} s); target {TARGETS['cold']}"
        )
        print(f"    stages (wall/CPU s): {_stages(doc)}")
        if args.compile_profile:
            by_stage = ", ".join(f"{k} {v:.2f}" for k, v in doc["by_stage"].items())
            print(f"    compile CPU s by stage: {by_stage}")
            print(
                f"    {doc['compiles']} compile calls; slowest, CPU s exclusive / inclusive of "
                "the compiles they triggered:"
            )
            for name, seconds, inclusive, sig, _ in doc["profile"]:
                print(f"      {seconds:6.3f} {inclusive:6.3f}  {name}  {sig}")
            twice = ", ".join(doc["twice"]) or "none"
            print(f"    compiled for more than one signature (> 5 ms each): {twice}")

    # --- command line ----------------------------------------------------------------------
    print(f"\n  command line start-up, fresh interpreter (median of {args.repeats}):")
    cli = "import sys, contextlib, io\nfrom fahvctl.cli import main\n"
    cli += "with contextlib.redirect_stdout(io.StringIO()):\n    main(sys.argv[1:])\n"
    for words in (["--help"], ["designs"], ["study", "seed", "--help"]):
        _run(cli, args=words)
        times = [_run(cli, args=words) for _ in range(args.repeats)]
        print(
            f"    fahvctl {' '.join(words):20s} wall {_median([t[0] for t in times]):.3f} s, "
            f"CPU {_median([t[1] for t in times]):.3f} s"
        )

    # --- imports ---------------------------------------------------------------------------
    print(f"\n  import cost, each module alone in a fresh interpreter (median of {args.repeats}):")
    probe = "import time, importlib, sys\nt0 = time.perf_counter()\n"
    probe += "importlib.import_module(sys.argv[1])\nprint(time.perf_counter() - t0)\n"
    for name in IMPORTS:
        try:
            values = [float(_run(probe, args=[name])[2]) for _ in range(args.repeats)]
        except SystemExit:
            print(f"    {name:22s} (not importable here)")
            continue
        print(f"    {name:22s} {_median(values):.3f} s")
    return 0


if __name__ == "__main__":
    sys.exit(main())
