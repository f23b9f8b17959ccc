#!/usr/bin/env bash
# Runs the same commands with two biped binaries and says whether their JSON outputs and exit
# codes are identical byte for byte, and if not, the largest difference between numbers (issue
# 14: every speed change keeps the answers to 1e-12); then `reproduce --quick` with each, and a
# `diff -r` of the two results directories (issue 22: every refactoring keeps every output of
# every robot).
#
# Usage: bench/same_outputs.sh BEFORE_BINARY AFTER_BINARY
set -euo pipefail
[[ $# -eq 2 ]] || { echo "usage: $0 BEFORE_BINARY AFTER_BINARY" >&2; exit 2; }
A="$1"
B="$2"
WORK="$(mktemp -d)"
trap 'rm -rf "$WORK"' EXIT
CMDS=(
    "simulate --scenario paper-step-by-step --feedback true-state --steps 10 --json"
    "simulate --scenario paper-smo --feedback true-state --steps 20 --json"
    "simulate --scenario paper-smo --steps 10 --json"
    "simulate --scenario paper-smo --steps 10 --friction 0.5 --json"
    "simulate --scenario paper-step-by-step --steps 10 --json"
    "simulate --scenario paper-smo --observer high-gain --steps 6 --json"
    "simulate --scenario paper-smo --observer ekf --steps 6 --json"
    "simulate --scenario paper-smo --observer ekf-geometry --steps 6 --json"
    "simulate --scenario paper-smo --noise 1e-4 --steps 6 --json"
    "simulate --scenario compass-gait --steps 20 --json"
    "poincare --scenario paper-smo --points 8 --json"
    "basin --scenario paper-smo --grid 2x2x3 --max-steps 6 --json"
    "return-map --scenario paper-smo --json"
    "inspect --q=-2.8798,-2.3562,-0.5236 --qdot=-1.5,1.5,0 --json"
    "benchmark --quick --json"
    # Drake's passive compass gait (issue 22: every robot through the gate).
    "return-map --scenario compass-gait --json"
    "basin --scenario compass-gait --grid 3x3 --json"
    "inspect --scenario compass-gait --q=0.3,-0.2 --qdot=1.5,1.8 --json"
    # RABBIT: the true state and each of its estimators on 4096-count encoders.
    "simulate --scenario rabbit --feedback true-state --steps 6 --json"
    "simulate --scenario rabbit --observer smo --encoder-counts 4096 --steps 4 --json"
    "simulate --scenario rabbit --observer high-gain --encoder-counts 4096 --steps 4 --json"
    "simulate --scenario rabbit --observer ekf --encoder-counts 4096 --steps 4 --json"
    "simulate --scenario rabbit --observer ekf-geometry --guard contact --encoder-counts 4096 --steps 4 --json"
    "return-map --scenario rabbit --json"
    "poincare --scenario rabbit --from -2.5 --to -0.5 --points 5 --json"
    "basin --scenario rabbit --grid 1x2x2 --max-steps 8 --json"
    "inspect --scenario rabbit --q=2.9416,3.5916,-0.02,-0.0854,-0.1 --qdot=-1.2,0.8,0,0.3,0 --json"
    "benchmark --robot rabbit --quick --json"
)
status=0
for c in "${CMDS[@]}"; do
    # shellcheck disable=SC2086
    rc_a=0; "$A" $c >"$WORK/a.json" 2>/dev/null || rc_a=$?
    # shellcheck disable=SC2086
    rc_b=0; "$B" $c >"$WORK/b.json" 2>/dev/null || rc_b=$?
    if [[ $rc_a != "$rc_b" ]]; then
        echo "DIFFERENT  $c: exit code $rc_a vs $rc_b"
        status=1
    elif cmp -s "$WORK/a.json" "$WORK/b.json"; then
        echo "identical  $c"
    else
        python3 - "$WORK/a.json" "$WORK/b.json" "$c" <<'EOF' || status=1
import json, sys
a, b, c = sys.argv[1:]
try:
    x, y = json.load(open(a)), json.load(open(b))
except ValueError as e:
    sys.exit(f"DIFFERENT  {c}: not JSON ({e})")
worst = [0.0]
def walk(u, v, path):
    if isinstance(u, dict) and isinstance(v, dict) and u.keys() == v.keys():
        for k in u:
            walk(u[k], v[k], path + "." + k)
    elif isinstance(u, list) and isinstance(v, list) and len(u) == len(v):
        for i, (p, q) in enumerate(zip(u, v)):
            walk(p, q, f"{path}[{i}]")
    elif isinstance(u, (int, float)) and isinstance(v, (int, float)) and not isinstance(u, bool):
        worst[0] = max(worst[0], abs(u - v))
    elif u != v:
        sys.exit(f"DIFFERENT  {c}: {path}: {u!r} vs {v!r}")
walk(x, y, "")
print(f"differs    {c}: largest numeric difference {worst[0]:.3e}")
sys.exit(0 if worst[0] <= 1e-12 else 1)
EOF
    fi
done
"$A" reproduce --quick --out "$WORK/ra" >/dev/null 2>&1 || { echo "reproduce --quick failed with $A"; status=1; }
"$B" reproduce --quick --out "$WORK/rb" >/dev/null 2>&1 || { echo "reproduce --quick failed with $B"; status=1; }
if diff -r "$WORK/ra" "$WORK/rb" >"$WORK/reproduce.diff"; then
    echo "identical  reproduce --quick (diff -r of $(find "$WORK/ra" -type f | wc -l) files)"
else
    echo "DIFFERENT  reproduce --quick:"
    head -40 "$WORK/reproduce.diff"
    status=1
fi
exit $status
