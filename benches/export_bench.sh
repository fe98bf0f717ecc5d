#!/usr/bin/env bash
# Times `pdd export` of a synthetic PDD (default: 30 drivers, 1024x512 JPEGs as the real
# camera) as a LeRobot v3.0 dataset and, for comparison, as WebDataset shards: median wall
# time and peak RSS over RUNS runs of each, alternating, plus the frames and bytes written.
# usage: benches/export_bench.sh [DRIVERS=30] [RUNS=3] [IMAGE_SIZE=1024x512]
# PDD_BENCH_DIR=DIR keeps the synthetic dataset in DIR and reuses it when it is there.
set -euo pipefail
cd "$(dirname "$0")/.."
drivers=${1:-30}
runs=${2:-3}
size=${3:-1024x512}
cargo build --release --quiet
source benches/compare_lib.sh
if [ -n "${PDD_BENCH_DIR:-}" ]; then
    work=$PDD_BENCH_DIR
    mkdir -p "$work"
    rm -f "$work"/*.wall "$work"/*.rss
else
    work=$(mktemp -d)
    trap 'rm -rf "$work"' EXIT
fi
pdd=./target/release/pdd
if [ ! -f "$work/splits.json" ]; then
    rm -rf "$work/raw" "$work/ds"
    $pdd synth --out "$work/raw" --drivers "$drivers" --image-size "$size" --json > /dev/null
    $pdd convert "$work/raw" --out "$work/ds" --json > /dev/null
    $pdd split "$work/ds" --out "$work/splits.json" --json > /dev/null
fi
for i in $(seq "$runs"); do
    for fmt in lerobot webdataset; do
        rm -rf "$work/out"
        sync
        /usr/bin/time -f '%e %M' -o "$work/time" $pdd export "$work/ds" --splits "$work/splits.json" --out "$work/out" --format "$fmt" --json > "$work/$fmt.json"
        read -r wall rss < "$work/time"
        echo "$wall" >> "$work/$fmt.wall"
        echo "$rss" >> "$work/$fmt.rss"
        du -sb "$work/out" | cut -f1 > "$work/$fmt.bytes"
    done
done
frames=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['total_frames'])" "$work/lerobot.json")
printf 'dataset: %d drivers, %s images, %d exported frames\n' "$drivers" "$size" "$frames"
for fmt in lerobot webdataset; do
    printf '%-11s median %.2f s, peak RSS median %.0f MB, %.0f MB written (%d runs)\n' "$fmt:" \
        "$(median < "$work/$fmt.wall")" "$(echo "$(median < "$work/$fmt.rss") / 1024" | bc -l)" \
        "$(echo "$(cat "$work/$fmt.bytes") / 1000000" | bc -l)" "$runs"
done
