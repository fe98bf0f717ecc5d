#!/usr/bin/env bash
# Times `pdd export` of a synthetic PDD (default: 30 drivers, 1024x512 JPEGs as the real
# camera) as a LeRobot v3.0 dataset and, for comparison, as WebDataset shards: median wall
# time and peak RSS over RUNS runs of each, alternating, plus the frames and bytes written.
# usage: benches/export_bench.sh [DRIVERS=30] [RUNS=3] [IMAGE_SIZE=1024x512]
set -euo pipefail
cd "$(dirname "$0")/.."
drivers=${1:-30}
runs=${2:-3}
size=${3:-1024x512}
cargo build --release --quiet
source benches/compare_lib.sh
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
pdd=./target/release/pdd
$pdd synth --out "$work/raw" --drivers "$drivers" --image-size "$size" --json > /dev/null
$pdd convert "$work/raw" --out "$work/ds" --json > /dev/null
$pdd split "$work/ds" --out "$work/splits.json" --json > /dev/null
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
