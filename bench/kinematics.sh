#!/usr/bin/env bash
# One control cycle's kinematics (KR 16-2: Jacobian, damped least squares with the singularity
# guard, joint limits), the servo law per vision frame, and scenario A's simulated run in wall
# time; writes the "kinematics" section of bench/RESULTS.md.
set -euo pipefail
cd "$(dirname "$0")/.."
cycles=${1:-100000}
cargo build --release -q -p ravs
out=$(mktemp -d)
target/release/ravs bench kinematics --cycles "$cycles" --json >"$out/k.json"
target/release/ravs sim A --ideal-features --json >"$out/a-ideal.json"
target/release/ravs sim A --json >"$out/a.json"
python3 bench/report.py kinematics "bench/kinematics.sh $cycles" "$out/k.json" "$out/a-ideal.json" "$out/a.json"
