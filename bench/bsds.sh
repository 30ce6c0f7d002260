#!/usr/bin/env bash
# Edge quality on the 100 BSDS500 validation images, standard protocol, for every detector;
# writes the "bsds" section of bench/RESULTS.md.
set -euo pipefail
cd "$(dirname "$0")/.."
val=${RAVS_BSDS_VAL:-../shared/data/bsds500/val}
conf=${RAVS_BSDS_CONFORMANCE:-../shared/data/bsds500/conformance}
cargo build --release -q -p ravs
out=$(mktemp -d)
# The official benchmark's own test case, next to what its MATLAB code printed.
target/release/ravs eval bsds --pred "$conf/png" --gt "$conf/groundTruth" --nthresh 5 --out "$out/conformance.json" >/dev/null
python3 bench/report.py conformance "ravs eval bsds --pred $conf/png --gt $conf/groundTruth --nthresh 5" "$out/conformance.json" "$conf/expected"
files=()
# One σ for the whole dataset, never per image: the default 2, and 3, which suits these
# 481x321 images better.
for sigma in 2 3; do
    for d in bfs-canny bfs-canny-linear bfs-canny-grey ft at kirsch; do
        target/release/ravs eval bsds --images "$val/images" --gt "$val/groundTruth" --detector "$d" --sigma "$sigma" --out "$out/$d-$sigma.json" >/dev/null
        files+=("$out/$d-$sigma.json")
    done
    # The default takes the gradient in CIELAB; the same detector on RGB and on grey.
    for colour in rgb grey; do
        target/release/ravs eval bsds --images "$val/images" --gt "$val/groundTruth" --detector bfs-canny --colour "$colour" --sigma "$sigma" --out "$out/$colour-$sigma.json" >/dev/null
        files+=("$out/$colour-$sigma.json")
    done
done
python3 bench/report.py bsds "bench/bsds.sh" "${files[@]}"
