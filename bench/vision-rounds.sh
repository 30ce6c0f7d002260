# Sourced by bench/vision.sh and bench/vision-native.sh, with their arguments [FRAMES] [ROUNDS]
# (default 30 frames, 5 rounds): builds ravs and sets $frames, $rounds, $image (the benchmark
# image, RAVS_BENCH_IMAGE to change it), $venv (bench/opencv-venv.sh) and $out (a fresh
# folder). `measure IMAGE SIZE...` then times ravs and OpenCV on one image: 1 thread once,
# then all threads in $rounds alternating rounds (ravs, then OpenCV), so that a busy spell on
# this shared machine falls on both sides alike and each round's ratio compares like with
# like. It writes ravs-1.json, cv-1.json, ravs-n.R.json and cv-n.R.json under $out.
frames=${1:-30}
rounds=${2:-5}
image=${RAVS_BENCH_IMAGE:-../shared/data/bsds500/val/images/3096.jpg}
. bench/opencv-venv.sh
cargo build --release -q -p ravs
out=$(mktemp -d)
# OpenCV blurs with ravs's default σ (DetectorParams::default), so both smooth alike.
sigma=3
measure() {
    local image=$1 s r threads
    shift
    local size_args=()
    for s in "$@"; do size_args+=(--size "$s"); done
    threads=$(nproc)
    ravs_run() { target/release/ravs bench vision --image "$image" --frames "$frames" --threads "$1" --json "${size_args[@]}"; }
    cv_run() { "$venv/bin/python" bench/opencv_baseline.py --image "$image" --frames "$frames" --threads "$1" --sigma "$sigma" "${size_args[@]}"; }
    ravs_run 1 >"$out/ravs-1.json"
    cv_run 1 >"$out/cv-1.json"
    for r in $(seq "$rounds"); do
        ravs_run "$threads" >"$out/ravs-n.$r.json"
        cv_run "$threads" >"$out/cv-n.$r.json"
    done
}
