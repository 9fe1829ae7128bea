#!/usr/bin/env bash
# Runs the ankled control loop (the main job: daemon + simulated prosthesis) for ~60 s and, in the
# same run, Debian's cyclictest (rt-tests) at the same period and priority, then prints both
# wake-up lateness distributions and their ratio, and beside them the loop's sample → command
# published latency (daemon side; with loop.trigger = "sensor" a wake-up plus one step), the
# sample → command applied latency (driver side) and the share of commands applied in their
# sample's period.
# Installs rt-tests if missing.
#   bash scripts/cyclictest-compare.sh [SECONDS [WALK ARGS...]]
# e.g. `bash scripts/cyclictest-compare.sh 60 --config F` (the rest goes to `ankled walk`).
set -euo pipefail
cd "$(dirname "$0")/.."
secs="${1:-60}"
shift || true
if ! command -v cyclictest >/dev/null; then
    apt-get update -qq && apt-get install -y -qq rt-tests >/dev/null
fi
cargo build --release --locked -q -p ankled --bin ankled --bin ankle-sim
bin="${CARGO_TARGET_DIR:-target}/release"
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT

# cyclictest: one SCHED_FIFO 80 thread (ankled's default priority), 1000 µs interval,
# clock_nanosleep (its default), memory locked, a 1 µs histogram up to 20 ms (overflows counted).
cyclictest -m -p 80 -i 1000 -t 1 -h 20000 -q -D "${secs}s" > "$tmp/cyclictest.txt" 2>&1 &
cpid=$!
strides=$(( secs > 4 ? secs - 3 : 1 ))
"$bin/ankled" walk --strides "$strides" "$@" > "$tmp/walk.txt" || true
wait "$cpid" || true

cat "$tmp/walk.txt"
echo
# Percentiles of cyclictest's histogram (rows: "<µs> <count>").
read -r c50 c99 c999 cmax cn < <(awk '
    /^[0-9]+[ \t]+[0-9]+/ { v[$1+0] += $2; n += $2 }
    /# Max Latencies/ { mx = $NF + 0 }
    /# Histogram Overflows/ { ov = $NF + 0 }
    END {
        n += ov
        acc = 0; p50 = p99 = p999 = -1
        for (i = 0; i <= 20000; i++) {
            acc += v[i]
            if (p50 < 0 && acc >= 0.5 * n) p50 = i
            if (p99 < 0 && acc >= 0.99 * n) p99 = i
            if (p999 < 0 && acc >= 0.999 * n) p999 = i
        }
        print p50, p99, p999, mx, n
    }' "$tmp/cyclictest.txt")
line=$(grep '^loop lateness:' "$tmp/walk.txt" || true)
num() { printf '%s\n' "$line" | sed -n "s/.*$1 \([0-9]*\) µs.*/\1/p"; }
a50=$(num p50); a99=$(num p99); a999=$(num 'p99\.9'); amax=$(num max)
echo "wake-up lateness, same run, ${secs} s (µs):"
printf '%-28s %8s %8s %8s %8s\n' "" p50 p99 p99.9 max
printf '%-28s %8s %8s %8s %8s\n' "cyclictest (FIFO 80, 1 kHz)" "$c50" "$c99" "$c999" "$cmax"
printf '%-28s %8s %8s %8s %8s\n' "ankled control loop" "$a50" "$a99" "$a999" "$amax"
ratio() { awk -v a="$1" -v b="$2" 'BEGIN { if (b > 0) printf "%.2f", a / b; else print "n/a" }'; }
printf '%-28s %8s %8s %8s %8s\n' "ratio ankled / cyclictest" "$(ratio "$a50" "$c50")" "$(ratio "$a99" "$c99")" "$(ratio "$a999" "$c999")" "$(ratio "$amax" "$cmax")"
line=$(grep '^sample → command published' "$tmp/walk.txt" || true)
s50=$(num p50); s99=$(num p99); s999=$(num 'p99\.9'); smax=$(num max)
printf '%-28s %8s %8s %8s %8s\n' "sample → command published" "$s50" "$s99" "$s999" "$smax"
printf '%-28s %8s %8s %8s %8s\n' "ratio to cyclictest" "$(ratio "$s50" "$c50")" "$(ratio "$s99" "$c99")" "$(ratio "$s999" "$c999")" "$(ratio "$smax" "$cmax")"
line=$(grep '^sensor-to-command latency' "$tmp/walk.txt" || true)
d50=$(num p50); d99=$(num p99); d999=$(num 'p99\.9'); dmax=$(num max)
printf '%-28s %8s %8s %8s %8s\n' "sample → command applied" "$d50" "$d99" "$d999" "$dmax"
printf '%-28s %8s %8s %8s %8s\n' "ratio to cyclictest" "$(ratio "$d50" "$c50")" "$(ratio "$d99" "$c99")" "$(ratio "$d999" "$c999")" "$(ratio "$dmax" "$cmax")"
same=$(grep -o 'applied in the same period: [^;]*' "$tmp/walk.txt" || echo "applied in the same period: n/a (timer trigger)")
echo "$same"
echo "(cyclictest samples: $cn; steal time on a shared VM shows up in both. With loop.trigger ="
echo " \"sensor\" the loop's lateness is its wake-up past the driver's sample time: it includes the"
echo " driver's publish and command_ready signal, which cyclictest's timer wake-up does not.)"
