#!/usr/bin/env bash
# Times `pdd convert` against the Python reference converter (json + pyarrow) on the same
# synthetic raw PDD and prints frames/s of both and the ratio (medians over RUNS runs).
# usage: benches/convert_bench.sh [DRIVERS=30] [RUNS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
drivers=${1:-30}
runs=${2:-3}
cargo build --release --quiet
python3 -c "import pyarrow" 2>/dev/null || pip install --quiet pyarrow
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
./target/release/pdd synth --out "$work/raw" --drivers "$drivers" --image-size 64x32 --json > "$work/synth.json"
frames=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['frames'])" "$work/synth.json")
median() { sort -n | awk '{a[NR]=$1} END {print a[int((NR+1)/2)]}'; }
rust=(); py=()
for i in $(seq "$runs"); do
    s=$(date +%s.%N); ./target/release/pdd convert "$work/raw" --out "$work/ds$i" --json > /dev/null; e=$(date +%s.%N)
    rust+=("$(echo "$e - $s" | bc -l)")
    s=$(date +%s.%N); python3 benches/convert_reference.py "$work/raw" "$work/py$i" > /dev/null; e=$(date +%s.%N)
    py+=("$(echo "$e - $s" | bc -l)")
    rm -rf "$work/ds$i" "$work/py$i"
done
rt=$(printf '%s\n' "${rust[@]}" | median); pt=$(printf '%s\n' "${py[@]}" | median)
printf 'frames: %d (%d drivers)\n' "$frames" "$drivers"
printf 'pdd convert:      median %.2f s  %8.0f frames/s\n' "$rt" "$(echo "$frames / $rt" | bc -l)"
printf 'python reference: median %.2f s  %8.0f frames/s\n' "$pt" "$(echo "$frames / $pt" | bc -l)"
printf 'ratio: %.1fx\n' "$(echo "$pt / $rt" | bc -l)"
