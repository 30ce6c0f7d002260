#!/usr/bin/env bash
# Run-time SIMD dispatch against a build for x86-64-v3 throughout (what .cargo/config.toml
# used to set for every build): `ravs bench vision` on the synthetic scene, on the benchmark
# image resized to the size, and on it mirror-tiled at its own scale (a photograph's detail per
# pixel, bench/tile_native.py), each with its edge-pixel count; both builds in alternating rounds,
# so that a busy spell falls on both alike. Prints the medians over the rounds, the ratio per
# stage and the kernels each build ran.
# Each frame runs twice: with the CPU's widest kernels, and capped at AVX2 (`--simd avx2`), so
# that an AVX-512 machine times the AVX2 forms too.
# Usage: bench/dispatch.sh [FRAMES] [ROUNDS] [SIZE]   (default 20 frames, 5 rounds, 4096x2160)
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-20}
rounds=${2:-5}
size=${3:-4096x2160}
image=${RAVS_BENCH_IMAGE:-../shared/data/bsds500/val/images/3096.jpg}
threads=$(nproc)
. bench/opencv-venv.sh
cargo build --release -q -p ravs
RUSTFLAGS="-C target-cpu=x86-64-v3" CARGO_TARGET_DIR=target/v3 cargo build --release -q -p ravs
out=$(mktemp -d)
"$venv/bin/python" bench/tile_native.py --image "$image" --size "$size" --out "$out/native.png"
for r in $(seq "$rounds"); do
    for b in dispatch:target/release/ravs v3:target/v3/release/ravs; do
        name=${b%%:*}
        bin=${b#*:}
        for simd in widest avx2; do
            cap=()
            [ "$simd" = widest ] || cap=(--simd "$simd")
            run=("$bin" bench vision --frames "$frames" --threads "$threads" --size "$size" --json "${cap[@]}")
            "${run[@]}" >"$out/$name.synthetic-$simd.$r.json"
            "${run[@]}" --image "$image" >"$out/$name.photo-$simd.$r.json"
            "${run[@]}" --image "$out/native.png" >"$out/$name.native-$simd.$r.json"
        done
    done
done
python3 - "$out" "$rounds" "$frames" "$size" "$threads" <<'PY'
import json, statistics, sys
out, rounds, frames, size, threads = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], sys.argv[5]
load = lambda b, f, r: json.load(open(f"{out}/{b}.{f}.{r}.json"))[0]
print(f"Command: `bench/dispatch.sh {frames} {rounds} {size}` ({threads} threads; medians over {rounds} rounds of {frames} frames, ms)")
for frame in [f"{f}-{s}" for s in ["widest", "avx2"] for f in ["synthetic", "photo", "native"]]:
    d = [load("dispatch", frame, r) for r in range(1, rounds + 1)]
    v = [load("v3", frame, r) for r in range(1, rounds + 1)]
    f, simd = frame.split("-")
    what = {"synthetic": "the synthetic scene", "photo": "the benchmark image resized",
            "native": "the benchmark image tiled at its own scale"}[f]
    what += {"widest": "", "avx2": ", kernels capped at AVX2"}[simd]
    print(f"\n{what}, {d[0]['edge_pixels']} edge pixels; kernels: dispatch {d[0]['simd']}, v3 {v[0]['simd']}\n")
    print("| stage | run-time dispatch | x86-64-v3 build | ratio (median of rounds) |")
    print("|---|---:|---:|---:|")
    for st in list(d[0]["stages"]) + ["total"]:
        get = lambda x: x["total"]["median_ms"] if st == "total" else x["stages"][st]["median_ms"]
        a, b = statistics.median(map(get, d)), statistics.median(map(get, v))
        ratios = [get(x) / get(y) for x, y in zip(d, v) if get(y) > 0]
        ratio = statistics.median(ratios) if ratios else float("nan")
        print(f"| {st} | {a:.3f} | {b:.3f} | {ratio:.3f} |")
PY
