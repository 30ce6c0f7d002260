#!/usr/bin/env bash
# Calibration against OpenCV on the same rendered views (known truth): chessboard detection
# time per view, calibration time for 15 and 50 views, intrinsics and hand-eye errors; writes
# the "calibrate" section of bench/RESULTS.md.
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/opencv-venv.sh
cargo build --release -q -p ravs
out=$(mktemp -d)
ravs=target/release/ravs
for set in 640x480:15 640x480:50 4096x2160:15; do
    size=${set%:*} views=${set#*:} dir=$out/$size-$views
    $ravs calibrate render --out "$dir" --size "$size" --views "$views" --seed 7 >/dev/null
    $ravs calibrate camera --images "$dir" --out "$dir/camera.toml" --json >"$dir/ravs.json"
    for m in tsai park daniilidis; do
        $ravs calibrate hand-eye --poses "$dir/poses.csv" --images "$dir" --camera "$dir/camera.toml" --method $m --out "$dir/he-$m.toml" --json >"$dir/he-$m.json"
    done
    "$venv/bin/python" bench/opencv_calibrate.py --images "$dir" --poses "$dir/poses.csv" >"$dir/opencv.json"
done
python3 bench/report.py calibrate "bench/calibrate.sh" "$out"
