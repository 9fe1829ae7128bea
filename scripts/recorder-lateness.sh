#!/usr/bin/env bash
# Loop lateness with the flight recorder off and on, measured in the same run: PAIRS pairs of
# walks of N strides (defaults 20 and 3), off and on alternating so that the VM's steal time
# falls on both alike; prints each walk's timing line, then the median p99 of each side and the
# median of the per-pair p99 ratios.
#   bash scripts/recorder-lateness.sh [STRIDES] [PAIRS]
set -euo pipefail
cd "$(dirname "$0")/.."
n=${1:-20}
pairs=${2:-3}
cargo build --release --locked -q -p ankled --bin ankled --bin ankle-sim
bin="${CARGO_TARGET_DIR:-target}/release/ankled"
dir=$(mktemp -d)
trap 'rm -rf "$dir"' EXIT
p99() { sed -E 's/.*p99 ([0-9]+) µs.*/\1/' <<<"$1"; }
offs=() ons=() ratios=()
for ((i = 1; i <= pairs; i++)); do
    off=$("$bin" walk --strides "$n" | grep 'loop lateness')
    on=$("$bin" walk --strides "$n" --record "$dir/$i" | grep 'loop lateness')
    echo "pair $i recorder off: $off"
    echo "pair $i recorder on:  $on"
    a=$(p99 "$off") b=$(p99 "$on")
    offs+=("$a") ons+=("$b")
    ratios+=("$(awk -v a="$a" -v b="$b" 'BEGIN { printf "%.2f", (a > 0 ? b / a : 0) }')")
done
median() { printf '%s\n' "$@" | sort -g | awk '{ v[NR] = $1 } END { print (NR % 2 ? v[(NR + 1) / 2] : (v[NR / 2] + v[NR / 2 + 1]) / 2) }'; }
echo "median p99: off $(median "${offs[@]}") µs, on $(median "${ons[@]}") µs; median ratio on/off $(median "${ratios[@]}") (per pair: ${ratios[*]})"
du -sh "$dir" | cut -f1 | sed 's/^/recorded: /'
