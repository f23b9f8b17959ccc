#!/usr/bin/env bash
# Side by side with the peers, each checked for the same answer before it is timed:
#
#   scipy  the plain numpy/scipy loop (bench/baseline/biped_baseline.py) against
#          `biped simulate --scenario paper-smo --feedback true-state` (agreement 1e-6 rad/s);
#   numba  the numba loop with a sympy-generated model (bench/numba/biped_numba.py) against
#          `biped simulate --scenario paper-step-by-step --feedback true-state` (10 steps,
#          agreement 1e-12 rad/s on every step's thetadot1-): numba cold (a fresh process that
#          compiles), cached (a fresh process loading numba's on-disk cache) and warm (calls in
#          one process after the first);
#   drake  Drake's CompassGait (bench/drake/compass_gait_bench.py, at the loosest accuracy that
#          gets every step period within 1e-9 s of Drake's tightest run) against
#          `biped simulate --scenario compass-gait` (20 steps; its periods must agree with
#          Drake's reference to 1e-9 s), and the same walker at that accuracy
#          (bench/drake/compass-gait-matched.toml: tolerance 1e-10, a 20 Hz loop clock).
#
# Usage: bench/compare.sh [STEPS]      (STEPS for the scipy part; default 10)
#        PARTS=numba,drake bench/compare.sh   (which parts; default scipy,numba,drake)
#        RUST_SIDE=example bench/compare.sh   (scipy part: time the crate's `walk` example)
#        RUST_RUNS=9 bench/compare.sh   (timed runs of each whole process; median and min)
#
# Rust is timed as a whole process (start-up included); the peers' in-process times are
# printed too. Every ratio is printed at the end, with the load average: on a shared machine
# repeat the script and compare minima.
set -euo pipefail

STEPS="${1:-10}"
RUST_RUNS="${RUST_RUNS:-5}"
PARTS="${PARTS:-scipy,numba,drake}"
TOL=1e-6
NUMPY_VERSION=2.3.5
SCIPY_VERSION=1.16.3
NUMBA_VERSION=0.68.1
SYMPY_VERSION=1.14.0
DRAKE_VERSION=1.51.1

BENCH_DIR="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
ROOT="$(cd "$BENCH_DIR/.." && pwd)"
VENV="$BENCH_DIR/.venv"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT

die() {
    echo "compare.sh: $*" >&2
    exit 1
}
has_part() { [[ ",$PARTS," == *",$1,"* ]]; }

[[ "$STEPS" =~ ^[1-9][0-9]*$ ]] || die "STEPS must be a positive integer, got '$STEPS'"
[[ "$RUST_RUNS" =~ ^[1-9][0-9]*$ ]] || die "RUST_RUNS must be a positive integer, got '$RUST_RUNS'"
for p in ${PARTS//,/ }; do
    [[ "$p" == scipy || "$p" == numba || "$p" == drake ]] || die "unknown part '$p' in PARTS"
done

# --- Python environment (pinned) ---------------------------------------------------------------
if [[ ! -x "$VENV/bin/python" ]]; then
    PY_BOOT="$(command -v python3.11 || command -v python3 || true)"
    [[ -n "$PY_BOOT" ]] || die "no python3 found to create $VENV"
    echo "creating $VENV with $("$PY_BOOT" --version 2>&1)" >&2
    "$PY_BOOT" -m venv "$VENV"
fi
PY="$VENV/bin/python"
WANT="numpy==$NUMPY_VERSION scipy==$SCIPY_VERSION"
has_part numba && WANT="$WANT numba==$NUMBA_VERSION sympy==$SYMPY_VERSION"
has_part drake && WANT="$WANT drake==$DRAKE_VERSION"
if ! "$PY" - $WANT <<'EOF' 2>/dev/null; then
import importlib.metadata as m, sys
sys.exit(0 if all(m.version(n) == v for n, v in (a.split("==") for a in sys.argv[1:])) else 1)
EOF
    echo "installing $WANT into $VENV" >&2
    # shellcheck disable=SC2086
    "$PY" -m pip install --quiet --disable-pip-version-check $WANT
fi

# Times a command RUST_RUNS times as a whole process (fork and exec included); prints the
# median and the minimum in seconds. Output of the last run goes to the file $1.
time_runs() {
    local out="$1"
    shift
    "$PY" - "$out" "$RUST_RUNS" "$@" <<'EOF'
import statistics, subprocess, sys, time
out, runs, cmd = sys.argv[1], int(sys.argv[2]), sys.argv[3:]
times = []
for _ in range(runs):
    with open(out, "wb") as f:
        t0 = time.perf_counter()
        subprocess.run(cmd, stdout=f, check=True)
        times.append(time.perf_counter() - t0)
print(statistics.median(times), min(times))
EOF
}

LOAD="$(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo unknown)"
cd "$ROOT"
echo "building the Rust CLI (release)" >&2
TARGET_DIR="${CARGO_TARGET_DIR:-$ROOT/target}"
BIN="$TARGET_DIR/release/biped"
cargo build --release -q --bin biped || die "cargo build failed"
SUMMARY=()

# --- scipy ---------------------------------------------------------------------------------------
if has_part scipy; then
    RUST_ARGS=(simulate --scenario paper-smo --feedback true-state --steps "$STEPS" --json)
    RUST_KIND="${RUST_SIDE:-cli}"
    [[ "$RUST_KIND" == cli || "$RUST_KIND" == example ]] || die "RUST_SIDE must be cli or example"
    SBIN="$BIN"
    # Untimed first run: warms the binary. If the CLI fails, fall back to the crate's example,
    # which prints one line per step with td1-=<value> (8 decimals, enough for a 1e-6 check).
    if [[ "$RUST_KIND" == cli ]] && ! "$SBIN" "${RUST_ARGS[@]}" >"$WORK/rust.out" 2>"$WORK/rust.err"; then
        echo "note: the CLI 'biped ${RUST_ARGS[*]}' failed: $(head -c 400 "$WORK/rust.err")" >&2
        echo "note: falling back to the walk example" >&2
        RUST_KIND=example
    fi
    if [[ "$RUST_KIND" == example ]]; then
        cargo build --release -q -p biped-core --example walk
        SBIN="$TARGET_DIR/release/examples/walk"
        RUST_ARGS=(paper-smo true-state "$STEPS")
        "$SBIN" "${RUST_ARGS[@]}" >"$WORK/rust.out" || die "the walk example failed too"
    fi
    read -r RUST_S RUST_MIN < <(time_runs "$WORK/rust.out" "$SBIN" "${RUST_ARGS[@]}")
    echo "running the Python baseline ($STEPS steps; a few seconds a step)" >&2
    read -r PY_S _ < <(RUST_RUNS=1 time_runs "$WORK/python.json" \
        "$PY" "$BENCH_DIR/baseline/biped_baseline.py" --steps "$STEPS" --json)
    echo "== scipy: plain numpy/scipy loop, paper-smo true-state, $STEPS steps"
    LINE="$("$PY" - "$RUST_KIND" "$WORK/rust.out" "$WORK/python.json" "$STEPS" "$TOL" "$RUST_S" "$PY_S" \
        "$RUST_MIN" "$RUST_RUNS" <<'EOF'
import json
import re
import sys

kind, rust_path, py_path, steps, tol, rust_s, py_s, rust_min, runs = sys.argv[1:]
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
print(f"{'step':>4} {'rust thetadot1-':>20} {'python thetadot1-':>20} {'|diff|':>10}", file=sys.stderr)
for i, (r, p) in enumerate(zip(rust_td, py_td), start=1):
    d = abs(r - p)
    worst = max(worst, d)
    if not d <= tol:  # also catches NaN
        bad.append(i)
    print(f"{i:>4} {r:>20.12f} {p:>20.12f} {d:>10.2e}{'  <-- FAIL' if i in bad else ''}",
          file=sys.stderr)
if bad:
    sys.exit(f"FAIL: thetadot1_minus differs by more than {tol:g} rad/s at steps {bad} "
             f"(max |diff| {worst:.3e})")
print(f"scipy: agreement {worst:.2e} rad/s over {steps} steps (tolerance {tol:g}); "
      f"python {py_s:.2f} s (in-process {py['wall_time_s']:.2f} s), "
      f"rust {rust_s:.3f} s ({kind}, median of {runs}; min {rust_min:.3f} s); "
      f"ratio {py_s / rust_s:.0f}x")
EOF
)" || die "scipy part failed"
    echo "$LINE"
    SUMMARY+=("$LINE")
fi

# --- numba ---------------------------------------------------------------------------------------
if has_part numba; then
    NB="$BENCH_DIR/numba"
    # The generated model must be what the derivation gives today.
    "$PY" "$NB/derive_model.py" --out "$WORK/model_gen.py" >/dev/null
    cmp -s "$WORK/model_gen.py" "$NB/model_gen.py" ||
        die "bench/numba/model_gen.py differs from what derive_model.py generates: regenerate it"
    RARGS=(simulate --scenario paper-step-by-step --feedback true-state --steps 10 --json)
    "$BIN" "${RARGS[@]}" >"$WORK/rust10.json"
    read -r R10_S R10_MIN < <(time_runs "$WORK/rust10.json" "$BIN" "${RARGS[@]}")
    echo "running the numba loop: a cold process (compiles; about 15 s), then cached ones" >&2
    rm -rf "$NB/__pycache__"
    read -r NB_COLD _ < <(RUST_RUNS=1 time_runs "$WORK/nb-cold.json" "$PY" "$NB/biped_numba.py" --steps 10 --json)
    read -r NB_CACHED NB_CACHED_MIN < <(time_runs "$WORK/nb-cached.json" "$PY" "$NB/biped_numba.py" --steps 10 --json)
    "$PY" "$NB/biped_numba.py" --steps 10 --json --repeat 20 >"$WORK/nb-warm.json"
    echo "== numba: sympy-generated model, same DOPRI5 and event location; paper-step-by-step true-state, 10 steps"
    LINE="$("$PY" - "$WORK/rust10.json" "$WORK/nb-warm.json" "$WORK/nb-cold.json" "$R10_S" "$R10_MIN" \
        "$NB_COLD" "$NB_CACHED" "$NB_CACHED_MIN" "$RUST_RUNS" <<'EOF'
import json, sys
rust_p, warm_p, cold_p = sys.argv[1:4]
r_med, r_min, nb_cold, nb_cached, nb_cached_min = map(float, sys.argv[4:9])
runs = int(sys.argv[9])
rust, warm, cold = (json.load(open(p)) for p in (rust_p, warm_p, cold_p))
if rust.get("outcome") != "walking" or warm["outcome"] != "walking":
    sys.exit("FAIL: a side did not walk 10 steps")
worst = 0.0
for a, b, c in zip(rust["steps"], warm["steps"], cold["steps"]):
    worst = max(worst, abs(a["thetadot1_minus"] - b["thetadot1_minus"]),
                abs(a["thetadot1_minus"] - c["thetadot1_minus"]))
if len(rust["steps"]) != 10 or len(warm["steps"]) != 10 or not worst <= 1e-12:
    sys.exit(f"FAIL: thetadot1_minus differs by {worst:.3e} rad/s (tolerance 1e-12)")
w = warm["warm_s"]
print(f"numba: agreement {worst:.2e} rad/s over 10 steps (tolerance 1e-12); "
      f"rust process {r_med * 1e3:.1f} ms (median of {runs}; min {r_min * 1e3:.1f} ms); "
      f"numba warm call {w['median'] * 1e3:.1f} ms (median of {len(w['runs'])}; min {w['min'] * 1e3:.1f} ms), "
      f"cached process {nb_cached:.2f} s (min {nb_cached_min:.2f} s), cold process {nb_cold:.1f} s; "
      f"ratio warm numba / rust process {w['median'] / r_med:.2f}x (minima {w['min'] / r_min:.2f}x), "
      f"cached process {nb_cached / r_med:.0f}x, cold process {nb_cold / r_med:.0f}x")
EOF
)" || die "numba part failed"
    echo "$LINE"
    SUMMARY+=("$LINE")
fi

# --- drake ---------------------------------------------------------------------------------------
if has_part drake; then
    CARGS=(simulate --scenario compass-gait --steps 20 --json)
    "$BIN" "${CARGS[@]}" >"$WORK/rustcg.json"
    read -r CG_S CG_MIN < <(time_runs "$WORK/rustcg.json" "$BIN" "${CARGS[@]}")
    # The same walker at the comparison's accuracy (tolerance 1e-10, a 20 Hz loop clock: the
    # passive robot has no controller, so the clock only splits the integration).
    MARGS=(simulate --config "$BENCH_DIR/drake/compass-gait-matched.toml" --steps 20 --json)
    "$BIN" "${MARGS[@]}" >"$WORK/rustcgm.json"
    read -r CGM_S CGM_MIN < <(time_runs "$WORK/rustcgm.json" "$BIN" "${MARGS[@]}")
    echo "running Drake's CompassGait (finds the matched accuracy, then times it)" >&2
    "$PY" "$BENCH_DIR/drake/compass_gait_bench.py" --steps 20 --repeat "$RUST_RUNS" >"$WORK/drake.json"
    echo "== drake: Drake's CompassGait at matched accuracy (periods to 1e-9 s), 20 steps"
    LINE="$("$PY" - "$WORK/rustcg.json" "$WORK/rustcgm.json" "$WORK/drake.json" "$CG_S" "$CG_MIN" \
        "$CGM_S" "$CGM_MIN" "$RUST_RUNS" <<'EOF'
import json, sys
drake = json.load(open(sys.argv[3]))
tried = drake["tried"][-1]
w = drake["walk_s"]
lines = [f"drake: Drake {drake['drake_version']} at accuracy {drake['matched_accuracy']:g} "
         f"(periods within {tried['max_period_diff']:.1e} s of its accuracy-{drake['reference_accuracy']:g} "
         f"run, {tried['integrator_steps']} steps): walk {w['median'] * 1e3:.1f} ms in-process "
         f"(median of {len(w['runs'])}; min {w['min'] * 1e3:.1f} ms)"]
runs = int(sys.argv[8])
for label, path, med, mn in (
    ("scenario compass-gait (1 kHz clock, tolerance 1e-12)", sys.argv[1], sys.argv[4], sys.argv[5]),
    ("compass-gait-matched.toml (20 Hz clock, tolerance 1e-10)", sys.argv[2], sys.argv[6], sys.argv[7]),
):
    rust = json.load(open(path))
    med, mn = float(med), float(mn)
    if rust.get("outcome") != "walking" or len(rust["steps"]) != 20:
        sys.exit(f"FAIL: the Rust compass gait ({label}) did not walk 20 steps")
    rp = [s["duration"] for s in rust["steps"]]
    worst = max(abs(a - b) for a, b in zip(rp, drake["periods"]))
    if not worst <= drake["period_tol"]:
        sys.exit(f"FAIL: the Rust step periods ({label}) differ from Drake's reference by {worst:.3e} s")
    lines.append(f"drake: rust, {label}: periods within {worst:.1e} s; process {med * 1e3:.1f} ms "
                 f"(median of {runs}; min {mn * 1e3:.1f} ms); ratio to Drake {w['median'] / med:.1f}x "
                 f"(minima {w['min'] / mn:.1f}x)")
print("\n".join(lines))
EOF
)" || die "drake part failed"
    echo "$LINE"
    while IFS= read -r l; do SUMMARY+=("$l"); done <<<"$LINE"
fi

echo "== summary (load average before the runs: $LOAD; now: $(cut -d' ' -f1-3 /proc/loadavg 2>/dev/null || echo unknown); $(nproc) cores)"
for l in "${SUMMARY[@]}"; do echo "$l"; done
