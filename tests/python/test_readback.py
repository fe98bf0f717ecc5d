"""The converted dataset reads back in polars and pyarrow, the tools researchers use, with
the same values as the raw JSON. Needs the built `pdd` binary (PDD_BIN, default
target/debug/pdd)."""
import json

import polars as pl
import pyarrow.dataset as ds
from conftest import make_dataset


def raw_frames(raw, driver, route):
    files = sorted((raw / "routes" / driver / route / "anno").glob("*.json"))
    return [json.loads(f.read_text()) for f in files]


def test_polars_and_pyarrow_read_the_hive_dataset(tmp_path):
    raw, out = make_dataset(tmp_path)
    manifest = json.loads((out / "manifest.json").read_text())
    frames = pl.scan_parquet(str(out / "frames" / "**" / "*.parquet"), hive_partitioning=True).collect()
    assert frames.height == manifest["counts"]["frames"]
    assert set(frames["driver_id"].unique()) == {"D01", "D02"}
    table = ds.dataset(str(out / "frames"), format="parquet", partitioning="hive").to_table()
    assert table.num_rows == frames.height

    route = frames.filter((pl.col("driver_id") == "D02") & (pl.col("route_id") == "R14")).sort("frame")
    js = raw_frames(raw, "D02", "R14")
    assert route.height == len(js)
    assert route["x_m"].to_list() == [j["location"][0] for j in js]
    assert route["speed_mps"].to_list() == [j["speed"] for j in js]
    assert route["throttle"].to_list() == [j["control"]["throttle"] for j in js]
    assert route["expert_target_speed_mps"].to_list() == [j["expert"]["target_speed"] for j in js]

    actors = pl.scan_parquet(str(out / "actors" / "**" / "*.parquet"), hive_partitioning=True).collect()
    assert actors.height == manifest["counts"]["actors"]
    drivers = pl.read_parquet(out / "drivers.parquet")
    assert drivers["driver_id"].to_list() == ["D01", "D02"]
    profile = json.loads((raw / "profiles" / "D01.json").read_text())
    assert drivers["age"][0] == profile["answers"]["age"]
    assert drivers["driving_purposes"][0].to_list() == profile["answers"]["driving_purposes"]
    routes = pl.read_parquet(out / "routes.parquet")
    assert routes.height == 40
    per_route = frames.group_by("driver_id", "route_id").len().sort("driver_id", "route_id")
    joined = routes.sort("driver_id", "route_id")
    assert per_route["len"].to_list() == joined["n_frames"].to_list()
