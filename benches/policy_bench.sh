#!/usr/bin/env bash
# Times `pdd policy train` (the default config: five variants, behaviour cloning then GRPO)
# and prints each variant's phase times and steps/s from its report, RUNS times, with the
# median total. Needs a converted dataset, its split, embeddings and augmentation, e.g. a
# `pdd demo` run directory (dataset/, split/splits.json, embeddings/, augment/).
# usage: benches/policy_bench.sh RUN_DIR [RUNS=3] [PROFILE=release]
set -euo pipefail
cd "$(dirname "$0")/.."
run=${1:?usage: benches/policy_bench.sh RUN_DIR [RUNS] [PROFILE]}
runs=${2:-3}
profile=${3:-release}
cargo build --profile "$profile" --quiet
bin=./target/$([ "$profile" = dev ] && echo debug || echo "$profile")/pdd
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
for i in $(seq "$runs"); do
    start=$(date +%s.%N)
    "$bin" policy train "$run/dataset" --splits "$run/split/splits.json" --embeddings "$run/embeddings" \
        --augment "$run/augment" --out "$work/policy" --force --json > "$work/report-$i.json"
    end=$(date +%s.%N)
    echo "$start $end" > "$work/time-$i"
done
python3 - "$work" "$runs" <<'PY'
import json, statistics, sys
work, runs = sys.argv[1], int(sys.argv[2])
totals = []
for i in range(1, runs + 1):
    start, end = map(float, open(f"{work}/time-{i}").read().split())
    totals.append(end - start)
    r = json.load(open(f"{work}/report-{i}.json"))
    print(f"run {i}: {end - start:.1f} s wall, {r['train_frames']} training frames")
    for v in r["variants"]:
        print(f"  {v['variant']:<12} BC {v['bc_seconds']:6.1f} s ({v['bc_steps_per_s']:6.1f} steps/s)   GRPO {v['grpo_seconds']:6.1f} s ({v['grpo_steps_per_s']:6.1f} steps/s)")
print(f"median wall time over {runs} runs: {statistics.median(totals):.1f} s")
PY
