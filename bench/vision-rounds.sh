# Sourced by bench/vision.sh and bench/vision-native.sh. `measure IMAGE SIZE...` times ravs and
# OpenCV on one image: 1 thread once, then all threads in $rounds alternating rounds (ravs, then
# OpenCV), so that a busy spell on this shared machine falls on both sides alike and each
# round's ratio compares like with like. Writes ravs-1.json, cv-1.json, ravs-n.R.json and
# cv-n.R.json under $out. Needs $venv (bench/opencv-venv.sh), $out, $frames and $rounds.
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
