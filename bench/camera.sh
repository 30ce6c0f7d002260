#!/usr/bin/env bash
# Real-camera path: Aravis's fake GigE Vision camera (arv-fake-gv-camera-0.8 on 127.0.0.1)
# through ravs-camera and ravs-vision, at 1920x1080 and 2048x2048 (the fake camera's largest)
# Mono8, at rising rates: frames the camera process published, frames lost (gaps in the
# camera's frame ids), arrival-to-features latency (median, p99) and the camera process's CPU
# per frame. Then the synthetic camera at the kr16 profile's 4096x2160 and 110 Hz. The fake
# camera, the camera and vision share the machine's cores.
# Usage: bench/camera.sh [SECONDS]   (default 8 per run)
set -euo pipefail
cd "$(dirname "$0")/.."
seconds=${1:-8}
cargo build --release -q -p ravs -p ravs-camera -p ravs-vision
ravs=target/release/ravs
arv-fake-gv-camera-0.8 -i 127.0.0.1 >/dev/null 2>&1 &
fake=$!
trap 'kill $fake 2>/dev/null || true' EXIT
for _ in $(seq 100); do
    "$ravs" camera list | grep -q Aravis-Fake-GV01 && break
done
echo "| source | size | asked Hz | published fps | lost | arrival -> features median ms | p99 ms | camera CPU ms/frame |"
echo "|---|---|---:|---:|---:|---:|---:|---:|"
row() {
    "$ravs" bench camera "$@" --seconds "$seconds" --json | python3 -c "$(cat <<'PY'
import json, sys
r = json.load(sys.stdin)
t = [s for s in r["stages"] if s["stage"] == "capture -> published"][0]["ms"]
cells = [r["camera"], r["size"], f'{r["rate_asked"]:g}', f'{r["fps"]:.1f}', f'{r["lost"]} ({r["lost_percent"]:.2f}%)',
         f'{t["median_ms"]:.2f}', f'{t["p99_ms"]:.2f}', f'{r["camera_cpu_ms_per_frame"]:.2f}']
print("| " + " | ".join(cells) + " |")
PY
)"
}
for size in 1920x1080 2048x2048; do
    for rate in 30 60 120; do
        row --id Aravis-Fake-GV01 --size "$size" --rate "$rate"
    done
done
row --size 4096x2160 --rate 110
