#!/usr/bin/env bash
# Times `pdd convert` against the Python reference converter (json + pyarrow) on the same
# synthetic raw PDD and prints frames/s of both and the ratio (medians over RUNS runs).
# Then the floor under both (benches/read_floor/read_floor.rs): opening and reading every
# file they read, with nothing parsed or written, on as many threads as pdd uses; and the
# ratio to the reference that a converter doing only that would reach.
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
sync  # the fresh raw files are written back before the clock starts
frames=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['frames'])" "$work/synth.json")
printf 'frames: %d (%d drivers)\n' "$frames" "$drivers"
source benches/compare_lib.sh
compare "$runs" "$frames" "pdd convert" './target/release/pdd convert "$work/raw" --out "$work/ds" --json' \
    "python reference" 'python3 benches/convert_reference.py "$work/raw" "$work/py"' 'rm -rf "$work/ds" "$work/py"; sync'
jobs=$(nproc)
rustc -O --edition 2021 benches/read_floor/read_floor.rs -o "$work/read_floor"
py=$COMPARE_B
for subs in anno,rgb anno; do
    f=$(for i in $(seq "$runs"); do "$work/read_floor" "$work/raw" "$subs" "$jobs" | cut -d' ' -f1; done | median)
    printf 'read floor (%s, %d threads): median %.3f s; reference / floor: %.1fx\n' "$subs" "$jobs" "$f" "$(echo "$py / $f" | bc -l)"
done
