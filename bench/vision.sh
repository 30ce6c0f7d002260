#!/usr/bin/env bash
# CPU vision pipeline against OpenCV in the same run, at the paper's four sizes, 1 thread and
# all threads; writes the "vision" section of bench/RESULTS.md.
# Usage: bench/vision.sh [FRAMES]   (default 30 frames per size)
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-30}
image=${RAVS_BENCH_IMAGE:-../shared/data/bsds500/val/images/3096.jpg}
sizes=(256x256 512x512 1024x960 4096x2160)
. bench/opencv-venv.sh
cargo build --release -q -p ravs
out=$(mktemp -d)
size_args=()
for s in "${sizes[@]}"; do size_args+=(--size "$s"); done
threads=$(nproc)
target/release/ravs bench vision --image "$image" --frames "$frames" --threads 1 --json "${size_args[@]}" >"$out/serial.json"
target/release/ravs bench vision --image "$image" --frames "$frames" --threads "$threads" --json "${size_args[@]}" >"$out/parallel.json"
# OpenCV blurs with ravs's default σ (DetectorParams::default), so both smooth alike.
sigma=3
"$venv/bin/python" bench/opencv_baseline.py --image "$image" --frames "$frames" --threads 1 --sigma "$sigma" "${size_args[@]}" >"$out/cv1.json"
"$venv/bin/python" bench/opencv_baseline.py --image "$image" --frames "$frames" --threads "$threads" --sigma "$sigma" "${size_args[@]}" >"$out/cvn.json"
python3 bench/report.py vision "bench/vision.sh $frames" "$out/serial.json" "$out/parallel.json" "$out/cv1.json" "$out/cvn.json"
