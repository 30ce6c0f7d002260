#!/usr/bin/env bash
# The GPU path (wgpu) on whatever adapter the machine has, against the CPU path in the same run:
# checks at every size that the GPU output equals the CPU's (edge map, thresholds, corners),
# then times the four sizes: device time per stage (timestamp queries), the end-to-end frame
# time with upload and readback (with and without host-side chain tracing), and the CPU path.
# Writes the "gpu" section of bench/RESULTS.md ("gpu-lavapipe" on Mesa's software device,
# whose figures are for correctness only). Made for one short run on an NVIDIA machine
# (under 8 minutes on an H100): it uses a prebuilt target/release/ravs when there is one
# (such machines may have no network to build with) and builds it otherwise.
# Usage: bench/gpu.sh [FRAMES]   (default 50; RAVS_GPU_SIZES overrides the sizes)
set -euo pipefail
cd "$(dirname "$0")/.."
frames=${1:-50}
read -r -a sizes <<<"${RAVS_GPU_SIZES:-256x256 512x512 1024x960 4096x2160}"
bin=target/release/ravs
[ -x "$bin" ] || cargo build --release -q -p ravs
# What the machine offers a wgpu program, for the record and for diagnosing a missing adapter.
command -v nvidia-smi >/dev/null && nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader || true
ls /usr/share/vulkan/icd.d /etc/vulkan/icd.d 2>/dev/null || true
ldconfig -p | grep -q 'libvulkan.so.1' || echo "warning: no Vulkan loader (libvulkan.so.1); wgpu will try GL" >&2
out=$(mktemp -d)
size_args=()
for s in "${sizes[@]}"; do size_args+=(--size "$s"); done
"$bin" bench vision --device gpu --check --frames 3 "${size_args[@]}" >/dev/null
echo "GPU output equals the CPU path's at ${sizes[*]}"
"$bin" bench vision --device gpu --frames "$frames" --json "${size_args[@]}" >"$out/gpu.json"
"$bin" bench vision --device gpu --no-chains --frames "$frames" --json "${size_args[@]}" >"$out/gpu_nochains.json"
"$bin" bench vision --device cpu --frames "$(( frames < 20 ? frames : 20 ))" --json "${size_args[@]}" >"$out/cpu.json"
python3 bench/report.py gpu "bench/gpu.sh $frames" "$out/gpu.json" "$out/gpu_nochains.json" "$out/cpu.json"
