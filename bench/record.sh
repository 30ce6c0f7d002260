#!/usr/bin/env bash
# `ravs record` on the running demo cell, zstd chunks (the default) against none in alternating
# rounds of one run: file size, messages written and frames the recorder missed.
set -euo pipefail
cd "$(dirname "$0")/.."
rounds=${1:-3}
seconds=${2:-5}
cargo build --release -q --workspace
out=$(mktemp -d)
trap 'kill -TERM "$run" 2>/dev/null; wait "$run" 2>/dev/null; rm -rf "$out"' EXIT
target/release/ravs run >"$out/run.log" 2>&1 &
run=$!
# The cell is up once vision publishes at the camera's rate.
until target/release/ravs status --json 2>/dev/null | grep -Eq '"vision_fps": *[1-9][0-9]'; do sleep 1; done
echo "| round | compression | MB | frames | frames missed | feature sets | states |"
echo "|---|---|---|---|---|---|---|"
for r in $(seq 1 "$rounds"); do
    for c in zstd none; do
        line=$(target/release/ravs record --out "$out/$c.mcap" --compression "$c" --seconds "$seconds")
        mb=$(( $(stat -c %s "$out/$c.mcap") / 1000000 ))
        # "<file>: F frames (M the camera sent in between were not taken), S feature sets, R robot states, C commands"
        read -r frames missed sets states < <(echo "$line" | sed -E 's/.*: ([0-9]+) frames \(([0-9]+) .*\), ([0-9]+) feature sets, ([0-9]+) robot states.*/\1 \2 \3 \4/')
        echo "| $r | $c | $mb | $frames | $missed | $sets | $states |"
        rm -f "$out/$c.mcap"
    done
done
