#!/usr/bin/env bash
# CPU vision pipeline against OpenCV in the same run, at the paper's four sizes, on two frames:
# a sparse one (a smooth image resized up) and a detailed one (a textured photograph: 5% edge
# pixels at 4096x2160); 1 thread and all threads (in alternating rounds, bench/vision-rounds.sh),
# OpenCV at its usual thresholds and at ravs's edge count; writes the "vision" (sparse) and
# "vision-detailed" sections of bench/RESULTS.md (with RAVS_BENCH_SIMD=avx2, "vision-avx2" and
# "vision-detailed-avx2": see bench/vision-rounds.sh).
# Usage: [RAVS_BENCH_SIMD=avx2] bench/vision.sh [FRAMES] [ROUNDS]   (default 30 frames per size, 5 rounds)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/vision-rounds.sh
sizes=(256x256 512x512 1024x960 4096x2160)
measure "$out/sparse" "$image" "${sizes[@]}"
measure "$out/detailed" "$detailed" "${sizes[@]}"
suffix=${simd:+-$simd}
command="${simd:+RAVS_BENCH_SIMD=$simd }bench/vision.sh $frames $rounds"
python3 bench/report.py "vision$suffix" "$command" "$out/sparse"
python3 bench/report.py "vision-detailed$suffix" "$command" "$out/detailed"
