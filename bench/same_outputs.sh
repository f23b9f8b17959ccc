#!/usr/bin/env bash
# Runs the same commands with two biped binaries and says whether their JSON outputs are
# identical byte for byte, and if not, the largest difference between numbers (issue 14: every
# speed change keeps the answers to 1e-12).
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
)
status=0
for c in "${CMDS[@]}"; do
    # shellcheck disable=SC2086
    "$A" $c >"$WORK/a.json" 2>/dev/null || true
    # shellcheck disable=SC2086
    "$B" $c >"$WORK/b.json" 2>/dev/null || true
    if cmp -s "$WORK/a.json" "$WORK/b.json"; then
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
exit $status
