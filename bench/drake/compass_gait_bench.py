#!/usr/bin/env python3
"""Times Drake's `CompassGait` walking N steps, at the loosest accuracy that gets every step
period to within `--period-tol` (default 1e-9 s) of Drake's own tightest run.

Issue 14's peer for `biped simulate --scenario compass-gait`: the same passive walker (Drake's
default parameters), from the initial condition of Drake's examples/compass_gait/simulate.cc,
simulated by Drake's own `Simulator` with its `runge_kutta5` error-controlled integrator and
its witness-function event isolation (the collision reset is Drake's). The simulator loop is
the one of `compass_gait_reference.py` (a monitor stops at Drake's witness, then
`AdvancePendingEvents` applies Drake's reset).

1. Drake walks the N steps at the reference accuracy `--ref-accuracy` (1e-13).
2. For each accuracy of `--accuracies` (loosest first), Drake walks again; the first one whose
   step periods all lie within `--period-tol` of the reference is the matched accuracy.
3. At the matched accuracy the walk is timed `--repeat` times, each on a fresh simulator
   (construction not timed); minimum and median are printed.

Prints one JSON object: the reference impact times and periods, the matched accuracy, the
timings, and the largest period difference at every accuracy tried. bench/compare.sh compares
the periods with the Rust CLI's and times the CLI.
"""

import argparse
import importlib.metadata
import json
import statistics
import sys
import time

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from compass_gait_reference import EXAMPLE_X0, walk  # noqa: E402


def periods(steps):
    t = [s["t_impact"] for s in steps]
    return t, [b - a for a, b in zip([0.0] + t[:-1], t)]


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--steps", type=int, default=20)
    ap.add_argument("--period-tol", type=float, default=1e-9)
    ap.add_argument("--ref-accuracy", type=float, default=1e-13)
    ap.add_argument(
        "--accuracies", default="1e-6,1e-7,1e-8,1e-9,1e-10,1e-11,1e-12",
        help="comma-separated, loosest first",
    )
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()

    ref_steps, ref_n = walk(EXAMPLE_X0, args.ref_accuracy, args.steps)
    ref_t, ref_p = periods(ref_steps)
    tried = []
    matched = None
    for acc in [float(a) for a in args.accuracies.split(",")]:
        steps, n_int = walk(EXAMPLE_X0, acc, args.steps)
        _, p = periods(steps)
        worst = max(abs(a - b) for a, b in zip(p, ref_p))
        tried.append({"accuracy": acc, "max_period_diff": worst, "integrator_steps": n_int})
        if worst <= args.period_tol:
            matched = acc
            break
    if matched is None:
        sys.exit(f"no accuracy of {args.accuracies} reached {args.period_tol:g} s")
    times = []
    for _ in range(args.repeat):
        t0 = time.perf_counter()
        walk(EXAMPLE_X0, matched, args.steps)
        times.append(time.perf_counter() - t0)
    print(
        json.dumps(
            {
                "drake_version": importlib.metadata.version("drake"),
                "steps": args.steps,
                "x0": EXAMPLE_X0,
                "reference_accuracy": args.ref_accuracy,
                "reference_integrator_steps": ref_n,
                "t_impact": ref_t,
                "periods": ref_p,
                "period_tol": args.period_tol,
                "matched_accuracy": matched,
                "tried": tried,
                "walk_s": {"runs": times, "min": min(times), "median": statistics.median(times)},
            }
        )
    )


if __name__ == "__main__":
    main()
