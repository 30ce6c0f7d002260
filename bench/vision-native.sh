#!/usr/bin/env bash
# The vision pipeline against OpenCV on a 4096x2160 frame with a photograph's detail per pixel
# (the benchmark image mirror-tiled at its own scale, bench/tile_native.py), 1 thread and all
# threads; writes the "vision-native" section of bench/RESULTS.md.
# Usage: bench/vision-native.sh [FRAMES]   (default 30 frames)
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-30}
image=${RAVS_BENCH_IMAGE:-../shared/data/bsds500/val/images/3096.jpg}
. bench/opencv-venv.sh
cargo build --release -q -p ravs
out=$(mktemp -d)
"$venv/bin/python" bench/tile_native.py --image "$image" --size 4096x2160 --out "$out/native.png"
threads=$(nproc)
# As in bench/vision.sh: OpenCV blurs with ravs's default σ.
sigma=3
for t in 1 "$threads"; do
    target/release/ravs bench vision --image "$out/native.png" --frames "$frames" --threads "$t" --json --size 4096x2160 >"$out/ravs$t.json"
    "$venv/bin/python" bench/opencv_baseline.py --image "$out/native.png" --frames "$frames" --threads "$t" --sigma "$sigma" --size 4096x2160 >"$out/cv$t.json"
done
python3 bench/report.py vision-native "bench/vision-native.sh $frames" "$out/ravs1.json" "$out/ravs$threads.json" "$out/cv1.json" "$out/cv$threads.json"
