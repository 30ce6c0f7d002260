#!/usr/bin/env bash
# How well the defaults chosen on the 100 BSDS500 validation images (the CIELAB chroma weight,
# BFS-Canny's raise of the high threshold) carry to images they were not chosen on: two-fold
# cross-validation, the set split into even and odd positions of the sorted image names.
# Prints ODS F per value and half: a table for the chroma weight, then one for the raise.
set -euo pipefail
cd "$(dirname "$0")/.."
val=${RAVS_BSDS_VAL:-../shared/data/bsds500/val}
sigma=${1:-3}
cargo build --release -q -p ravs
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
i=0
for f in $(ls "$val/images" | sort); do
    half=$((i % 2)); i=$((i + 1))
    mkdir -p "$tmp/$half/images" "$tmp/$half/gt"
    ln -s "$(realpath "$val/images/$f")" "$tmp/$half/images/$f"
    ln -s "$(realpath "$val/groundTruth/${f%.*}.mat")" "$tmp/$half/gt/${f%.*}.mat"
done
ods() { target/release/ravs eval bsds --images "$tmp/$1/images" --gt "$tmp/$1/gt" --sigma "$sigma" "${@:2}" | awk '$1 == "ODS" { print $5 }'; }
echo "| colour | even half | odd half |"
echo "|---|---|---|"
for c in 1 1.5 2 2.5 3; do
    echo "| lab, chroma $c | $(ods 0 --chroma "$c") | $(ods 1 --chroma "$c") |"
done
echo "| rgb | $(ods 0 --colour rgb) | $(ods 1 --colour rgb) |"
echo
echo "| raise (bins of 1/16 octave) | lab, even half | lab, odd half | grey, even half | grey, odd half |"
echo "|---|---|---|---|---|"
for r in 0 4 6 8 10 12; do
    echo "| $r | $(ods 0 --raise "$r") | $(ods 1 --raise "$r") | $(ods 0 --raise "$r" --colour grey) | $(ods 1 --raise "$r" --colour grey) |"
done
