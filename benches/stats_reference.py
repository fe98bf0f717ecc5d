"""Reference for `pdd stats`: the same statistics written the way a researcher would in
pandas (+ NumPy, SciPy's savgol_filter for Comfort), over the same Parquet dataset.

Used by benches/stats_bench.sh to time `pdd stats` against, and to cross-check its
route_stats values column by column.

usage: python stats_reference.py DATASET OUT_DIR
"""
import json
import os
import sys

import numpy as np
import pandas as pd
from scipy.signal import savgol_filter

KEYS = ["driver_id", "route_id"]
SIGNALS = [
    ("throttle", "throttle", ""), ("brake", "brake", ""), ("steer", "steer", ""),
    ("abs_steer", "abs_steer", ""), ("speed_mps", "speed", "_mps"),
    ("accel_lon_mps2", "accel_lon", "_mps2"), ("abs_accel_lon_mps2", "abs_accel_lon", "_mps2"),
    ("abs_accel_lat_mps2", "abs_accel_lat", "_mps2"), ("jerk_lon_mps3", "jerk_lon", "_mps3"),
    ("yaw_rate_dps", "yaw_rate", "_dps"),
]
LIMITS = dict(lon=(-4.05, 2.40), lat=4.89, mag_jerk=8.37, lon_jerk=4.13, yaw_acc=1.93, yaw_rate=0.95)


def load(ds):
    frames = pd.read_parquet(os.path.join(ds, "frames"), engine="pyarrow")
    for k in KEYS:
        frames[k] = frames[k].astype(str)
    routes = pd.read_parquet(os.path.join(ds, "routes.parquet"))
    frames = frames.merge(routes[KEYS + ["scenario_type", "fps"]], on=KEYS, how="left")
    frames = frames.sort_values(KEYS + ["frame"], kind="stable").reset_index(drop=True)
    g = frames.groupby(KEYS, sort=False)
    frames["abs_steer"] = frames["steer"].abs()
    frames["abs_accel_lon_mps2"] = frames["accel_lon_mps2"].abs()
    frames["abs_accel_lat_mps2"] = frames["accel_lat_mps2"].abs()
    frames["jerk_lon_mps3"] = g["accel_lon_mps2"].diff() / g["timestamp_s"].diff()
    prev = g["speed_mps"].shift(1)
    frames["stop_start"] = (frames["speed_mps"] < 0.3) & (prev >= 0.3)
    frames["above_limit"] = np.where(frames["speed_limit_kmh"].isna(), np.nan,
                                     (frames["speed_mps"] * 3.6 > frames["speed_limit_kmh"]).astype(float))
    return frames, routes


def frame_stats(frames, by):
    g = frames.groupby(by, sort=True)
    out = pd.DataFrame({"n_frames": g.size()})
    for c, name, unit in SIGNALS:
        col = g[c]
        out[f"{name}_mean{unit}"] = col.mean()
        out[f"{name}_std{unit}"] = col.std(ddof=1)
        for q, tag in [(0.05, "p5"), (0.5, "p50"), (0.95, "p95")]:
            out[f"{name}_{tag}{unit}"] = col.quantile(q)
    out["headway_mean_m"] = g["front_vehicle_distance_m"].mean()
    out["headway_mean_s"] = g["headway_s"].mean()
    out["ttc_min_s"] = g["ttc_s"].min()
    for t, tag in [(1.5, "1p5"), (3.0, "3")]:
        out[f"ttc_under_{tag}s_frac"] = (frames["ttc_s"] < t).groupby([frames[b] for b in by]).mean()
    out["speed_minus_expert_mean_mps"] = g["speed_minus_expert_mps"].mean()
    ok = frames["expert_target_speed_mps"] >= 0.5
    num = frames["speed_mps"].where(ok, 0.0).groupby([frames[b] for b in by]).sum()
    den = frames["expert_target_speed_mps"].where(ok, 0.0).groupby([frames[b] for b in by]).sum()
    out["speed_over_expert_ratio"] = num / den
    out["above_speed_limit_frac"] = g["above_limit"].mean()
    return out


def unwrap(x):
    adj = np.zeros_like(x)
    adj[1:] = np.cumsum(np.round(np.diff(x) / (2 * np.pi)))
    return x - 2 * np.pi * adj


def chunk_ok(ax, ay, lon, lat, yaw, delta, b2d):
    w = min(7, len(ax))
    sg = lambda x, d=0: savgol_filter(x, w, 2, deriv=d, delta=delta if d else 1.0)
    rate = unwrap(yaw if b2d else np.radians(yaw))
    yaw_acc = sg(rate) if b2d else sg(rate, 1)
    rate_s = sg(rate)
    lon_s, lat_s = sg(lon), sg(lat)
    mag_s = sg(np.hypot(ax, ay))
    inside = lambda v, lo, hi: bool(np.all((v > lo) & (v < hi)))
    return all([
        inside(lon_s, *LIMITS["lon"]), inside(lat_s, -LIMITS["lat"], LIMITS["lat"]),
        inside(sg(mag_s, 1), -LIMITS["mag_jerk"], LIMITS["mag_jerk"]),
        inside(sg(lon_s, 1), -LIMITS["lon_jerk"], LIMITS["lon_jerk"]),
        inside(yaw_acc, -LIMITS["yaw_acc"], LIMITS["yaw_acc"]),
        inside(rate_s, -LIMITS["yaw_rate"], LIMITS["yaw_rate"]),
    ])


def comfort(r, b2d):
    cols = [r[c].to_numpy() for c in ["ax_mps2", "ay_mps2", "accel_lon_mps2", "accel_lat_mps2", "yaw_rate_dps"]]
    n = len(cols[0])
    if n < 3:
        return np.nan
    delta = 0.1 if b2d else 1.0 / r["fps"].iloc[0]
    spans = [(0, n)] if n <= 20 else [(i * 20, i * 20 + 20) for i in range(n // 20)]
    res = [chunk_ok(*[c[a:b] for c in cols], delta, b2d) for a, b in spans]
    return sum(res) / len(res)


def route_only(frames, ds):
    g = frames.groupby(KEYS, sort=True)
    out = pd.DataFrame({"travel_time_s": g["timestamp_s"].max() - g["timestamp_s"].min()})
    lcc = g["lane_change_count"].max() - g["lane_change_count"].min()
    lane_changed = (frames["lane_id"] != g["lane_id"].shift(1)) & frames["lane_id"].notna() & g["lane_id"].shift(1).notna()
    out["lane_changes"] = lcc.fillna(lane_changed.groupby([frames[k] for k in KEYS]).sum()).astype("int64")
    out["n_stops"] = g["stop_start"].sum().astype("int64")
    out["scenario_type"] = g["scenario_type"].first()
    out["comfort_corrected"] = g.apply(lambda r: comfort(r, False), include_groups=False)
    out["comfort_b2d"] = g.apply(lambda r: comfort(r, True), include_groups=False)
    actors = pd.read_parquet(os.path.join(ds, "actors"), columns=KEYS + ["frame", "kind", "speed_mps", "distance_m"])
    for k in KEYS:
        actors[k] = actors[k].astype(str)
    near = actors[(actors["kind"] == "vehicle") & (actors["distance_m"] <= 50.0) & (actors["speed_mps"] >= 0.1)]
    traffic = near.groupby(KEYS + ["frame"])["speed_mps"].mean().rename("traffic").reset_index()
    both = frames[KEYS + ["frame", "speed_mps"]].merge(traffic, on=KEYS + ["frame"])
    e = both.groupby(KEYS)[["speed_mps", "traffic"]].mean()
    out["efficiency_pct"] = (100 * e["speed_mps"] / e["traffic"]).where(e["traffic"] >= 0.5)
    return out


def feature_stats(ds):
    frames = pd.read_parquet(os.path.join(ds, "frames"), engine="pyarrow")
    cols = [c for c in frames.columns if c not in KEYS and pd.api.types.is_numeric_dtype(frames[c])
            and not pd.api.types.is_bool_dtype(frames[c])]
    g = frames.groupby([frames[k].astype(str) for k in KEYS])
    out = {}
    for c in cols:
        n, m, s = g[c].count(), g[c].mean(), g[c].std(ddof=0).fillna(0.0)
        keep = n > 0
        n, m, s = n[keep], m[keep], s[keep]
        mean = float((n * m).sum() / n.sum())
        var = float((n * (s * s + (m - mean) ** 2)).sum() / n.sum())
        x = frames[c].dropna().astype(float)
        out[c] = dict(count=int(n.sum()), min=float(x.min()), max=float(x.max()), mean=mean, std=var ** 0.5,
                      **{t: float(x.quantile(q)) for q, t in [(0.01, "q01"), (0.1, "q10"), (0.5, "q50"), (0.9, "q90"), (0.99, "q99")]})
    return out


def main(ds, out):
    os.makedirs(out, exist_ok=True)
    frames, routes = load(ds)
    route = frame_stats(frames, KEYS).join(route_only(frames, ds))
    per_route = route[["travel_time_s", "lane_changes", "n_stops", "comfort_corrected", "comfort_b2d", "efficiency_pct"]].reset_index()
    for name, by in [("scenario_stats", ["driver_id", "scenario_type"]), ("driver_stats", ["driver_id"])]:
        t = frame_stats(frames, by)
        rm = per_route.merge(routes[KEYS + ["scenario_type"]], on=KEYS).groupby(by).agg(
            n_routes=("route_id", "count"), travel_time_mean_s=("travel_time_s", "mean"),
            lane_changes_per_route=("lane_changes", "mean"), stops_per_route=("n_stops", "mean"),
            comfort_corrected_mean=("comfort_corrected", "mean"), comfort_b2d_mean=("comfort_b2d", "mean"),
            efficiency_mean_pct=("efficiency_pct", "mean"))
        t.join(rm).reset_index().to_parquet(os.path.join(out, f"{name}.parquet"))
    route.reset_index().to_parquet(os.path.join(out, "route_stats.parquet"))
    with open(os.path.join(out, "stats.json"), "w") as f:
        json.dump({"columns": feature_stats(ds)}, f, indent=1)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
