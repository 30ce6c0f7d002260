#!/usr/bin/env bash
# CPU vision pipeline against OpenCV in the same run, at the paper's four sizes, 1 thread and
# all threads (in alternating rounds, bench/vision-rounds.sh); writes the "vision" section of
# bench/RESULTS.md.
# Usage: bench/vision.sh [FRAMES] [ROUNDS]   (default 30 frames per size, 5 rounds)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/vision-rounds.sh
measure "$image" 256x256 512x512 1024x960 4096x2160
python3 bench/report.py vision "bench/vision.sh $frames $rounds" "$out"
