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
printf 'frames: %d (%d drivers)\n' "$frames" "$drivers"
source benches/compare_lib.sh
compare "$runs" "$frames" "pdd convert" 'rm -rf "$work/ds"; ./target/release/pdd convert "$work/raw" --out "$work/ds" --json' \
    "python reference" 'rm -rf "$work/py"; python3 benches/convert_reference.py "$work/raw" "$work/py"'
