"""The overhead of the Python package: the 10-step walk of paper-smo on observer 1 from Python
(`biped_observer.simulate`, which also builds the run's JSON, fingerprint and numpy arrays)
against the same walk through the Rust library (`crates/biped-core/examples/walk_timing.rs`),
interleaved in rounds so both see the same machine load; and the cost per sample of a Python
observer.

    cargo build --release -p biped-core --example walk_timing
    python python/benchmarks/walk.py [ROUNDS]

Prints one JSON object (recorded in README.md beside this file).
"""

import json
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

import biped_observer as bo

ROOT = Path(__file__).resolve().parents[2]
TARGET = Path(os.environ.get("CARGO_TARGET_DIR", ROOT / "target"))
EXAMPLE = TARGET / "release" / "examples" / "walk_timing"
ROUNDS = int(sys.argv[1]) if len(sys.argv) > 1 else 10
PER_ROUND = 20


class HeldTorso:
    """A trivial Python observer (the measured joints, the torso held at its initial
    estimate): what is timed is the loop calling Python at every sample."""

    uses_velocities = True

    def __init__(self):
        self.calls = 0

    def reset(self, x_hat0):
        self.x = np.array(x_hat0, dtype=float)

    def update(self, m, torque, dt):
        self.calls += 1
        self.x = np.array([m.qdot[0], m.qdot[1], 0.0, m.q[0], m.q[1], self.x[5]])
        return self.x

    def impact(self, torque, dt):
        return self.x.copy(), self.x.copy()


def python_walks(n):
    sc = bo.Scenario.builtin("paper-smo")
    times = []
    for _ in range(n):
        t = time.perf_counter()
        run = bo.simulate(sc, observer="smo", steps=10)
        times.append(time.perf_counter() - t)
        assert run.outcome == "walking" and run.steps_completed == 10
    return times


def rust_walks(n):
    out = subprocess.run([str(EXAMPLE), str(n)], capture_output=True, text=True, check=True)
    return json.loads(out.stdout)


def main():
    bo.simulate("paper-smo", observer="smo", steps=10)  # warm-up (page faults, caches)
    py, rs, samples = [], [], None
    for _ in range(ROUNDS):
        py.append(statistics.median(python_walks(PER_ROUND)))
        r = rust_walks(PER_ROUND)
        rs.append(r["median_s"])
        samples = r["samples"]
    py_med, rs_med = statistics.median(py), statistics.median(rs)

    # A Python observer: wall time per update call (the loop, the sensor, the controller and
    # the Python call with its arrays), against observer 1's cost per sample in the same loop.
    obs = HeldTorso()
    t = time.perf_counter()
    run = bo.simulate("paper-smo", observer=obs, steps=1)
    py_obs = (time.perf_counter() - t) / obs.calls
    print(json.dumps({
        "date": time.strftime("%Y-%m-%d", time.gmtime()),
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, {platform.processor() or platform.platform()}",
        "python": platform.python_version(),
        "rounds": ROUNDS,
        "walks_per_round": PER_ROUND,
        "samples_per_walk": samples,
        "python_walk_median_s": py_med,
        "rust_walk_median_s": rs_med,
        "overhead_percent": 100.0 * (py_med / rs_med - 1.0),
        "rust_cost_per_sample_us": 1e6 * rs_med / samples,
        "python_observer_calls": obs.calls,
        "python_observer_outcome": run.outcome,
        "python_observer_cost_per_sample_us": 1e6 * py_obs,
    }, indent=2))


if __name__ == "__main__":
    main()
