#!/usr/bin/env bash
# The main job: builds ankled and ankle-sim (release), then runs `ankled walk`: the simulated
# prosthesis and the daemon as two processes over iceoryx2 shared memory on the embedded default
# configuration and gait, walking 10 strides, and prints the scored summary.
# Extra arguments go to `ankled walk` (e.g. --strides 20, --motor ec4pole30_14, --config FILE).
set -euo pipefail
cd "$(dirname "$0")/.."
cargo build --release --locked -q -p ankled --bin ankled --bin ankle-sim
exec "${CARGO_TARGET_DIR:-target}/release/ankled" walk "$@"
