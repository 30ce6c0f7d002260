# Sourced by bench/vision.sh and bench/vision-native.sh, with their arguments [FRAMES] [ROUNDS]
# (default 30 frames, 5 rounds): builds ravs and sets $frames, $rounds, $image (the sparse
# benchmark image, RAVS_BENCH_IMAGE to change it), $detailed (the detailed one,
# RAVS_BENCH_DETAILED), $venv (bench/opencv-venv.sh), $out (a fresh folder) and $simd: with
# RAVS_BENCH_SIMD=avx2 (or portable) both sides run at most those kernels, ravs through
# `--simd`, OpenCV with its wider dispatched forms disabled (OPENCV_CPU_DISABLE), as on a CPU
# without AVX-512; empty, each runs the CPU's widest.
# `measure DIR IMAGE SIZE...` then times ravs and OpenCV on one image, OpenCV both at its usual
# thresholds and at those that give ravs's edge count: 1 thread once,
# then all threads in $rounds alternating rounds (ravs, then OpenCV), so that a busy spell on
# this shared machine falls on both sides alike and each round's ratio compares like with
# like. Each round also times ravs's edges alone (--no-corners), like for like with OpenCV's
# Canny. It writes ravs-1.json, cv-1.json, ravs-n.R.json, ravs-e.R.json and cv-n.R.json under DIR.
frames=${1:-30}
rounds=${2:-5}
image=${RAVS_BENCH_IMAGE:-../shared/data/bsds500/val/images/3096.jpg}
simd=${RAVS_BENCH_SIMD:-}
ravs_simd=() cv_disable=
case "$simd" in
    "") ;;
    avx2) ravs_simd=(--simd avx2) cv_disable=AVX512-SKX,AVX512-CLX ;;
    portable) ravs_simd=(--simd portable) cv_disable=SSE4.1,SSE4.2,AVX,FP16,AVX2,AVX_VNNI,AVX512-SKX,AVX512-CLX ;;
    *) echo "RAVS_BENCH_SIMD=$simd: expected avx2 or portable (or unset)" >&2; exit 2 ;;
esac
# A textured photograph: at 4096x2160 the default detector marks 5% of the pixels as edges.
detailed=${RAVS_BENCH_DETAILED:-../shared/data/bsds500/val/images/167083.jpg}
. bench/opencv-venv.sh
cargo build --release -q -p ravs
out=$(mktemp -d)
# OpenCV blurs with ravs's default σ (DetectorParams::default), so both smooth alike.
sigma=3
measure() {
    local dir=$1 image=$2 s r threads
    shift 2
    mkdir -p "$dir"
    local size_args=()
    for s in "$@"; do size_args+=(--size "$s"); done
    threads=$(nproc)
    ravs_run() { target/release/ravs bench vision --image "$image" --frames "$frames" --threads "$1" --json "${ravs_simd[@]}" "${size_args[@]}" "${@:2}"; }
    ravs_run 1 >"$dir/ravs-1.json"
    # OpenCV also at the thresholds that give ravs's edge count, size by size.
    local match_args=()
    for s in $(python3 -c 'import json, sys; print(" ".join(str(r["edge_pixels"]) for r in json.load(open(sys.argv[1]))))' "$dir/ravs-1.json"); do
        match_args+=(--match "$s")
    done
    cv_run() { OPENCV_CPU_DISABLE=$cv_disable "$venv/bin/python" bench/opencv_baseline.py --image "$image" --frames "$frames" --threads "$1" --sigma "$sigma" "${size_args[@]}" "${match_args[@]}"; }
    cv_run 1 >"$dir/cv-1.json"
    for r in $(seq "$rounds"); do
        ravs_run "$threads" >"$dir/ravs-n.$r.json"
        ravs_run "$threads" --no-corners >"$dir/ravs-e.$r.json"
        cv_run "$threads" >"$dir/cv-n.$r.json"
    done
}
