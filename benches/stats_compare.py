"""Compares the tables of `pdd stats` with those of benches/stats_reference.py, column by
column, and prints the largest relative difference of each table (and any column over 1e-9).

usage: python stats_compare.py PDD_STATS_DIR REFERENCE_DIR
"""
import json
import os
import sys

import numpy as np
import pandas as pd

TABLES = {"route_stats": ["driver_id", "route_id"], "scenario_stats": ["driver_id", "scenario_type"],
          "driver_stats": ["driver_id"]}


def rel(a, b):
    a, b = np.asarray(a, float), np.asarray(b, float)
    both_nan = np.isnan(a) & np.isnan(b)
    d = np.abs(a - b) / (1.0 + np.abs(b))
    d[both_nan] = 0.0
    d[np.isnan(d)] = np.inf  # one side null
    return float(d.max()) if len(d) else 0.0


def main(pdd_dir, ref_dir):
    worst_all = 0.0
    for name, keys in TABLES.items():
        p = pd.read_parquet(os.path.join(pdd_dir, f"{name}.parquet")).set_index(keys).sort_index()
        r = pd.read_parquet(os.path.join(ref_dir, f"{name}.parquet")).set_index(keys).sort_index()
        assert list(p.index) == list(r.index), f"{name}: different rows"
        shared = [c for c in r.columns if c in p.columns and pd.api.types.is_numeric_dtype(r[c])]
        diffs = {c: rel(p[c], r[c]) for c in shared}
        worst = max(diffs.values())
        worst_all = max(worst_all, worst)
        print(f"{name}: {len(p)} rows, {len(shared)} columns compared, max relative difference {worst:.2e}")
        for c, d in diffs.items():
            if d > 1e-9:
                print(f"  {c}: {d:.3e}")
    p = json.load(open(os.path.join(pdd_dir, "stats.json")))["columns"]
    r = json.load(open(os.path.join(ref_dir, "stats.json")))["columns"]
    assert sorted(p) == sorted(r), f"stats.json columns differ: {sorted(set(p) ^ set(r))}"
    worst = max(rel([p[c][k]], [r[c][k]]) for c in r for k in r[c])
    worst_all = max(worst_all, worst)
    print(f"stats.json: {len(r)} columns, max relative difference {worst:.2e}")
    return 0 if worst_all <= 1e-9 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1], sys.argv[2]))
