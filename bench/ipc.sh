#!/usr/bin/env bash
# Shared-memory latency through the ravs layer, raw iceoryx2 (same QoS) and a Unix socket, and
# camera-to-features stages at 4096x2160 with the real processes; writes the "ipc" section of
# bench/RESULTS.md.
set -euo pipefail
cd "$(dirname "$0")/.."
messages=${1:-20000}
frames=${2:-200}
cargo build --release -q --workspace
out=$(mktemp -d)
target/release/ravs bench ipc --messages "$messages" --frames "$frames" --pipeline-seconds 10 --json >"$out/ipc.json"
python3 bench/report.py ipc "bench/ipc.sh $messages $frames" "$out/ipc.json"
