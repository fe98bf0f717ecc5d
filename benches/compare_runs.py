#!/usr/bin/env python3
"""Compares two pipeline run folders (for example `pdd demo` before and after a change) file
by file and says which files differ.

Usage: benches/compare_runs.py BEFORE AFTER [--show N] [--allow PREFIX ...]

`--allow PREFIX` (repeatable) lists files whose difference is expected (for example
`.fingerprints/`, the pipeline's resume keys, when a change adds fields to a config section):
they are listed apart and do not fail the comparison.

Both runs must have been made with the same run directory path (run one, rename it, run the
other at the same path), since artifacts record absolute paths.

Files are compared byte for byte, except the wall-clock measurements a run records, which
are masked on both sides before comparing (and named in the output):
- `timing.json` of `pdd policy eval` (wall-clock only) is skipped;
- JSON keys that hold wall-clock time or throughput (TIMING_KEYS) are removed;
- CSV columns of those names are removed;
- in the report's Markdown and HTML, "N steps/s" is masked.
Exit status: 0 when nothing else differs, 1 otherwise.
"""

import json
import os
import re
import sys

SKIPPED = {"timing.json"}
TIMING_KEYS = {
    "elapsed_s", "frames_per_s", "seconds", "train_seconds", "steps_per_s", "windows_per_s",
    "bc_seconds", "bc_steps_per_s", "grpo_seconds", "grpo_steps_per_s", "wall_s", "sim_wall_s",
    "real_time_factor",
}
STEPS_PER_S = re.compile(rb"[0-9.]+ steps/s")


def files(root):
    out = {}
    for d, _, names in os.walk(root):
        for n in names:
            p = os.path.join(d, n)
            out[os.path.relpath(p, root)] = p
    return out


def strip_timing(v):
    if isinstance(v, dict):
        return {k: strip_timing(x) for k, x in v.items() if k not in TIMING_KEYS}
    if isinstance(v, list):
        return [strip_timing(x) for x in v]
    return v


def masked(rel, data):
    """The bytes compared for file `rel`, and whether a mask was applied."""
    if rel.endswith(".json") or rel.endswith(".jsonl"):
        try:
            if rel.endswith(".jsonl"):
                rows = [json.loads(l) for l in data.splitlines() if l.strip()]
                return json.dumps([strip_timing(r) for r in rows], sort_keys=True).encode(), True
            return json.dumps(strip_timing(json.loads(data)), sort_keys=True).encode(), True
        except ValueError:
            return data, False
    if rel.endswith(".csv"):
        lines = data.decode("utf-8", "replace").splitlines()
        if not lines:
            return data, False
        header = lines[0].split(",")
        keep = [i for i, h in enumerate(header) if h not in TIMING_KEYS]
        if len(keep) == len(header):
            return data, False
        rows = [",".join(r.split(",")[i] for i in keep if i < len(r.split(","))) for r in lines]
        return "\n".join(rows).encode(), True
    if rel.endswith(".md") or rel.endswith(".html"):
        m = STEPS_PER_S.sub(b"N steps/s", data)
        return m, m != data
    return data, False


def main():
    args = sys.argv[1:]
    show = 10
    if "--show" in args:
        i = args.index("--show")
        show = int(args[i + 1])
        del args[i:i + 2]
    allowed = []
    while "--allow" in args:
        i = args.index("--allow")
        allowed.append(args[i + 1])
        del args[i:i + 2]
    if len(args) != 2:
        print(__doc__)
        return 2
    a, b = files(args[0]), files(args[1])
    only_a = sorted(set(a) - set(b))
    only_b = sorted(set(b) - set(a))
    same, masked_same, differ, skipped = [], [], [], []
    for rel in sorted(set(a) & set(b)):
        if os.path.basename(rel) in SKIPPED:
            skipped.append(rel)
            continue
        da, db = open(a[rel], "rb").read(), open(b[rel], "rb").read()
        if da == db:
            same.append(rel)
            continue
        ma, used = masked(rel, da)
        mb, _ = masked(rel, db)
        if used and ma == mb:
            masked_same.append(rel)
        else:
            differ.append(rel)
    expected = [r for r in differ if any(r.startswith(p) for p in allowed)]
    differ = [r for r in differ if r not in expected]
    print(f"{len(same)} files byte-identical, {len(masked_same)} identical once wall-clock fields are masked, "
          f"{len(skipped)} skipped (wall-clock only), {len(expected)} differ as allowed, {len(differ)} differ, {len(only_a)} only in {args[0]}, "
          f"{len(only_b)} only in {args[1]}")
    for title, items in [("identical once masked", masked_same), ("skipped", skipped), ("differ as allowed", expected), ("differ", differ),
                         (f"only in {args[0]}", only_a), (f"only in {args[1]}", only_b)]:
        if items:
            print(f"{title}:")
            for rel in items[:show]:
                print(f"  {rel}")
            if len(items) > show:
                print(f"  ... and {len(items) - show} more")
    return 0 if not (differ or only_a or only_b) else 1


if __name__ == "__main__":
    sys.exit(main())
