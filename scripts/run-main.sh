#!/usr/bin/env bash
# The main job: builds and runs ankled on the embedded default config and gait.
set -euo pipefail
cd "$(dirname "$0")/.."
cargo run --release --locked -q -p ankled -- "$@"
