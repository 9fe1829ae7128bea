#!/usr/bin/env bash
# The position loop's gain sweep of the controller docs ("PID gains"): release walks of 10 scored
# strides on each motor choice at k_p = 10, 40 and 160 /s (every other key at its default), with
# the tracking, saturation and safe-state lines of each walk's summary.
#   bash scripts/kp-sweep.sh [STRIDES]
set -euo pipefail
cd "$(dirname "$0")/.."
strides="${1:-10}"
cargo build --release --locked -q -p ankled --bin ankled --bin ankle-sim
bin="${CARGO_TARGET_DIR:-target}/release"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
for m in ec4pole30_14 re30_86; do
    for kp in 10 40 160; do
        printf '[pid]\nkp_per_s = %s.0\n' "$kp" > "$tmp/kp.toml"
        echo "== motor $m, pid.kp_per_s = $kp"
        "$bin/ankled" walk --strides "$strides" --motor "$m" --config "$tmp/kp.toml" 2>&1 |
            grep -E "^actuator torque tracking|^ankle torque vs reference|^saturation|safe-state" || true
    done
done
