#!/usr/bin/env bash
# Runs `systemd-analyze verify` on dist/systemd/ankled.service. verify checks that ExecStart's
# binary exists, so the unit is checked with its ExecStart pointed at the built binary (the only
# change); everything else is verified as shipped. Installs systemd's tools if missing.
set -euo pipefail
cd "$(dirname "$0")/.."
if ! command -v systemd-analyze >/dev/null; then
    apt-get update -qq && apt-get install -y -qq systemd >/dev/null
fi
bin="${1:-${CARGO_TARGET_DIR:-target}/debug/ankled}"
[ -x "$bin" ] || cargo build -q -p ankled --bin ankled
bin=$(readlink -f "$bin")
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
sed "s|^ExecStart=/usr/local/bin/ankled|ExecStart=$bin|" dist/systemd/ankled.service > "$tmp/ankled.service"
out=$(systemd-analyze verify "$tmp/ankled.service" 2>&1 || true)
# Complaints about other units on the host (not ours) are not our business.
ours=$(printf '%s\n' "$out" | grep -F "ankled.service" || true)
if [ -n "$ours" ]; then
    printf '%s\n' "$ours"
    echo "systemd-analyze verify: FAILED"
    exit 1
fi
echo "systemd-analyze verify dist/systemd/ankled.service: ok"
