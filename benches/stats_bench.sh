#!/usr/bin/env bash
# Times `pdd stats` against the same computation in pandas (benches/stats_reference.py)
# over the same converted synthetic PDD, prints the medians over RUNS runs and their ratio,
# then checks that both computed the same values (benches/stats_compare.py).
# usage: benches/stats_bench.sh [DRIVERS=30] [RUNS=3]
set -euo pipefail
cd "$(dirname "$0")/.."
drivers=${1:-30}
runs=${2:-3}
cargo build --release --quiet
venv=benches/.venv-bench
if [ ! -x "$venv/bin/python" ]; then
    python3 -m venv "$venv"
    "$venv/bin/python" -m pip install --quiet --disable-pip-version-check -r tests/python/requirements.txt
fi
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
./target/release/pdd synth --out "$work/raw" --drivers "$drivers" --image-size 64x32 --json > /dev/null
./target/release/pdd convert "$work/raw" --out "$work/ds" --json > "$work/convert.json"
frames=$(python3 -c "import json,sys; print(json.load(open(sys.argv[1]))['counts']['frames'])" "$work/convert.json")
printf 'frames: %d (%d drivers)\n' "$frames" "$drivers"
source benches/compare_lib.sh
compare "$runs" "$frames" "pdd stats (polars)" './target/release/pdd stats "$work/ds" --out "$work/st" --force --json' \
    "pandas reference" '"$venv/bin/python" benches/stats_reference.py "$work/ds" "$work/py"'
"$venv/bin/python" benches/stats_compare.py "$work/st" "$work/py"
