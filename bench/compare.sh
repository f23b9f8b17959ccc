#!/usr/bin/env bash
# Side-by-side baseline: the Rust closed loop against a plain numpy/scipy implementation of the
# same model, controller, sample rate and impact handling (bench/baseline/biped_baseline.py).
#
# Usage: bench/compare.sh [STEPS]   (default 10)
#        RUST_SIDE=example bench/compare.sh   (time the crate's `walk` example instead of the CLI)
#        RUST_RUNS=9 bench/compare.sh   (timed Rust runs, median kept; default 5)
#
# 1. creates bench/.venv with pinned numpy and scipy if missing;
# 2. builds the Rust CLI and runs it once untimed (so neither compilation nor a cold cache is
#    timed), then times `biped simulate --scenario paper-smo --feedback true-state` RUST_RUNS
#    times (median);
# 3. times the Python baseline on the same scenario;
# 4. fails (non-zero exit) unless every step's thetadot1_minus agrees within 1e-6 rad/s;
# 5. prints both wall-clock times and their ratio.
set -euo pipefail

STEPS="${1:-10}"
RUST_RUNS="${RUST_RUNS:-5}"
TOL=1e-6
NUMPY_VERSION=2.3.5
SCIPY_VERSION=1.16.3

BENCH_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$BENCH_DIR/.." && pwd)"
VENV="$BENCH_DIR/.venv"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

die() {
    echo "compare.sh: $*" >&2
    exit 1
}

[[ "$STEPS" =~ ^[1-9][0-9]*$ ]] || die "STEPS must be a positive integer, got '$STEPS'"
[[ "$RUST_RUNS" =~ ^[1-9][0-9]*$ ]] || die "RUST_RUNS must be a positive integer, got '$RUST_RUNS'"

# --- (a) Python environment --------------------------------------------------------------------
if [[ ! -x "$VENV/bin/python" ]]; then
    PY_BOOT="$(command -v python3.11 || command -v python3 || true)"
    [[ -n "$PY_BOOT" ]] || die "no python3 found to create $VENV"
    echo "creating $VENV with $("$PY_BOOT" --version 2>&1)" >&2
    "$PY_BOOT" -m venv "$VENV"
fi
PY="$VENV/bin/python"
if ! "$PY" -c "import numpy, scipy, sys
sys.exit(0 if (numpy.__version__, scipy.__version__) == ('$NUMPY_VERSION', '$SCIPY_VERSION') else 1)" 2>/dev/null; then
    echo "installing numpy==$NUMPY_VERSION scipy==$SCIPY_VERSION into $VENV" >&2
    "$PY" -m pip install --quiet --disable-pip-version-check \
        "numpy==$NUMPY_VERSION" "scipy==$SCIPY_VERSION"
fi

now() { date +%s.%N; }
elapsed() { "$PY" -c "import sys; print(float(sys.argv[2]) - float(sys.argv[1]))" "$1" "$2"; }

# --- (b) Rust side -----------------------------------------------------------------------------
# Wall-clock times on a shared machine depend on what else runs: the load is printed with them.
LOAD="$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo unknown)"
cd "$ROOT"
echo "building the Rust CLI (release)" >&2
TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="$TARGET_DIR/release/biped"
RUST_ARGS=(simulate --scenario paper-smo --feedback true-state --steps "$STEPS" --json)
RUST_KIND="${RUST_SIDE:-cli}"
[[ "$RUST_KIND" == cli || "$RUST_KIND" == example ]] || die "RUST_SIDE must be cli or example"
# Untimed first run: compiles if needed and warms the binary.
if [[ "$RUST_KIND" == cli ]] && ! { cargo build --release -q --bin biped 2>"$WORK/rust.err" \
        && "$BIN" "${RUST_ARGS[@]}" >"$WORK/rust.out" 2>"$WORK/rust.err"; }; then
    # The CLI (or its `simulate`) is missing or failed: fall back to the crate's example, which
    # prints one line per step with td1-=<value> (8 decimals, enough for a 1e-6 check).
    echo "note: the CLI 'biped ${RUST_ARGS[*]}' failed: $(head -c 400 "$WORK/rust.err")" >&2
    echo "note: falling back to the walk example" >&2
    RUST_KIND=example
fi
if [[ "$RUST_KIND" == example ]]; then
    cargo build --release -q -p biped-core --example walk
    BIN="$TARGET_DIR/release/examples/walk"
    RUST_ARGS=(paper-smo true-state "$STEPS")
    "$BIN" "${RUST_ARGS[@]}" >"$WORK/rust.out" || die "the walk example failed too"
fi
# The untimed run above warmed the binary; now the timed ones. The Rust run is short (about
# 0.1 s), so one scheduling hiccup on a shared machine is a large fraction of it: time it
# RUST_RUNS times and keep the median.
RUST_TIMES=()
for _ in $(seq "$RUST_RUNS"); do
    t0="$(now)"
    "$BIN" "${RUST_ARGS[@]}" >"$WORK/rust.out"
    t1="$(now)"
    RUST_TIMES+=("$(elapsed "$t0" "$t1")")
done
RUST_S="$("$PY" -c "import statistics, sys; print(statistics.median(map(float, sys.argv[1:])))" "${RUST_TIMES[@]}")"
RUST_MIN="$("$PY" -c "import sys; print(min(map(float, sys.argv[1:])))" "${RUST_TIMES[@]}")"

# --- Python side -------------------------------------------------------------------------------
echo "running the Python baseline ($STEPS steps; a few seconds a step)" >&2
t0="$(now)"
"$PY" "$BENCH_DIR/baseline/biped_baseline.py" --steps "$STEPS" --json >"$WORK/python.json"
t1="$(now)"
PY_S="$(elapsed "$t0" "$t1")"

# --- (c) agreement and (d) timings --------------------------------------------------------------
"$PY" - "$RUST_KIND" "$WORK/rust.out" "$WORK/python.json" "$STEPS" "$TOL" "$RUST_S" "$PY_S" \
    "$RUST_MIN" "$RUST_RUNS" "$LOAD" <<'EOF'
import json
import re
import sys

kind, rust_path, py_path, steps, tol, rust_s, py_s, rust_min, runs, load = sys.argv[1:]
steps, tol, rust_s, py_s = int(steps), float(tol), float(rust_s), float(py_s)
rust_min, runs = float(rust_min), int(runs)

if kind == "cli":
    rust = json.load(open(rust_path))
    if rust.get("outcome") != "walking":
        sys.exit(f"FAIL: the Rust run did not walk: outcome {rust.get('outcome')!r}")
    rust_td = [s["thetadot1_minus"] for s in rust["steps"]]
else:
    rust_td = [float(m) for m in re.findall(r"td1-=([-+0-9.eE]+)", open(rust_path).read())]
py = json.load(open(py_path))
py_td = [s["thetadot1_minus"] for s in py["steps"]]

if len(rust_td) != steps or len(py_td) != steps:
    sys.exit(f"FAIL: expected {steps} steps, rust gave {len(rust_td)}, python {len(py_td)}")
worst = 0.0
bad = []
print(f"{'step':>4} {'rust thetadot1-':>20} {'python thetadot1-':>20} {'|diff|':>10}")
for i, (r, p) in enumerate(zip(rust_td, py_td), start=1):
    d = abs(r - p)
    worst = max(worst, d)
    if not d <= tol:  # also catches NaN
        bad.append(i)
    print(f"{i:>4} {r:>20.12f} {p:>20.12f} {d:>10.2e}{'  <-- FAIL' if i in bad else ''}")
if bad:
    sys.exit(f"FAIL: thetadot1_minus differs by more than {tol:g} rad/s at steps {bad} "
             f"(max |diff| {worst:.3e})")
print(f"agreement: max |diff| {worst:.2e} rad/s over {steps} steps (tolerance {tol:g})")
print(f"python: {py_s:.2f} s (in-process {py['wall_time_s']:.2f} s), "
      f"rust: {rust_s:.3f} s ({kind}, median of {runs}; min {rust_min:.3f} s), "
      f"ratio: {py_s / rust_s:.0f}x")
print(f"load average before the comparison: {load}")
EOF
