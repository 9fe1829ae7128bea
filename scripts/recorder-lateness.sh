#!/usr/bin/env bash
# Loop lateness with the flight recorder off and on, in the same run: two walks of N strides
# (default 20) back to back, then both timing lines and the p99 ratio.
#   bash scripts/recorder-lateness.sh [STRIDES]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-20}
cargo build --release --locked -q -p ankled --bin ankled --bin ankle-sim
bin="${CARGO_TARGET_DIR:-target}/release/ankled"
dir=$(mktemp -d)
off=$("$bin" walk --strides "$n" | grep 'loop lateness')
on=$("$bin" walk --strides "$n" --record "$dir" | grep 'loop lateness')
echo "recorder off: $off"
echo "recorder on:  $on"
p99() { sed -E 's/.*p99 ([0-9]+) µs.*/\1/' <<<"$1"; }
awk -v a="$(p99 "$off")" -v b="$(p99 "$on")" 'BEGIN { printf "p99 ratio on/off: %.2f\n", (a > 0 ? b / a : 0) }'
ls -l "$dir"
