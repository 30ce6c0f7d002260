#!/usr/bin/env bash
# Calibration against OpenCV on the same rendered views (known truth): chessboard detection
# time per view, calibration time for 15 and 50 views, intrinsics and hand-eye errors; writes
# the "calibrate" section of bench/RESULTS.md.
# Usage: bench/calibrate.sh   (CALIBRATE_SETS, SIZE:VIEWS:SEEDS, by default
# "640x480:15:8 640x480:50:8 4096x2160:15:3": at 4096x2160 OpenCV takes minutes per seed)
set -euo pipefail
cd "$(dirname "$0")/.."
. bench/opencv-venv.sh
cargo build --release -q -p ravs
out=$(mktemp -d)
ravs=target/release/ravs
# Each set is rendered with several seeds: one rendering's errors are one sample of each
# tool's estimation noise, so the report compares their means (and counts the seeds each wins).
for set in ${CALIBRATE_SETS:-640x480:15:8 640x480:50:8 4096x2160:15:3}; do
    IFS=: read -r size views seeds <<<"$set"
    for seed in $(seq "$seeds"); do
    dir=$out/$size-$views-s$seed
    $ravs calibrate render --out "$dir" --size "$size" --views "$views" --seed "$seed" >/dev/null
    $ravs calibrate camera --images "$dir" --out "$dir/camera.toml" --json >"$dir/ravs.json"
    for m in tsai park daniilidis; do
        $ravs calibrate hand-eye --poses "$dir/poses.csv" --images "$dir" --camera "$dir/camera.toml" --method $m --out "$dir/he-$m.toml" --json >"$dir/he-$m.json"
    done
    "$venv/bin/python" bench/opencv_calibrate.py --images "$dir" --poses "$dir/poses.csv" --cache "$dir/opencv-corners.json" >"$dir/opencv.json"
    # Where the tools found different views, both again on the views both found: errors on
    # the same input (OpenCV reuses its corners).
    common=$(python3 -c 'import json, sys; a, b = (set(json.load(open(p))["used"]) for p in sys.argv[1:]); print(" ".join(sorted(a & b)) if a != b else "")' "$dir/ravs.json" "$dir/opencv.json")
    if [ -n "$common" ]; then
        same=$out/common/$size-$views-s$seed
        mkdir -p "$same"
        cp "$dir/truth.toml" "$dir/hand_eye_truth.toml" "$dir/poses.csv" "$same/"
        for v in $common; do ln -s "$dir/$v" "$same/$v"; done
        $ravs calibrate camera --images "$same" --out "$same/camera.toml" --json >"$same/ravs.json"
        "$venv/bin/python" bench/opencv_calibrate.py --images "$same" --poses "$same/poses.csv" --cache "$dir/opencv-corners.json" >"$same/opencv.json"
    fi
    done
done
python3 bench/report.py calibrate "bench/calibrate.sh" "$out"
