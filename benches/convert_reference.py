"""Reference converter: the straightforward script a researcher would write (json + pyarrow).

Reads every frame annotation of a raw PDD and writes the frames, actors and signals tables
as one Parquet file per route, with the same core columns as `pdd convert`. Used only to
measure `pdd convert` against (benches/convert_bench.sh).

usage: python3 benches/convert_reference.py RAW_DIR OUT_DIR
"""
import json
import math
import os
import sys

import pyarrow as pa
import pyarrow.parquet as pq


def frame_row(a):
    yaw = math.radians(a["rotation"][2])
    fw, rt = (math.cos(yaw), math.sin(yaw)), (-math.sin(yaw), math.cos(yaw))
    acc = a["acceleration"]
    fv = a.get("front_vehicle_info")
    dist = a["distance_to_front_vehicle"] if fv else None
    fspeed = math.sqrt(sum(v * v for v in fv["velocity"])) if fv else None
    speed = a["speed"]
    return {
        "frame": a["frame"], "timestamp_s": a["timestamp"],
        "x_m": a["location"][0], "y_m": a["location"][1], "z_m": a["location"][2],
        "roll_deg": a["rotation"][0], "pitch_deg": a["rotation"][1], "yaw_deg": a["rotation"][2],
        "vx_mps": a["velocity"][0], "vy_mps": a["velocity"][1], "vz_mps": a["velocity"][2], "speed_mps": speed,
        "ax_mps2": acc[0], "ay_mps2": acc[1], "az_mps2": acc[2],
        "accel_lon_mps2": acc[0] * fw[0] + acc[1] * fw[1], "accel_lat_mps2": acc[0] * rt[0] + acc[1] * rt[1],
        "yaw_rate_dps": a["angular_velocity"][2],
        "throttle": a["control"]["throttle"], "brake": a["control"]["brake"], "steer": a["control"]["steer"],
        "gear": a["control"]["gear"], "hand_brake": a["control"]["hand_brake"], "reverse": a["control"]["reverse"],
        "speed_limit_kmh": a["speed_limit"], "lane_id": a["lane_info"]["lane_id"], "lane_type": a["lane_info"]["lane_type"],
        "lane_width_m": a["lane_info"]["lane_width"], "is_junction": a["lane_info"]["is_junction"],
        "lane_change_count": a["lane_change_count"],
        "expert_throttle": a["expert"]["throttle"], "expert_brake": a["expert"]["brake"], "expert_steer": a["expert"]["steer"],
        "expert_target_speed_mps": a["expert"]["target_speed"],
        "target_point_x_m": a["target_point"][0], "target_point_y_m": a["target_point"][1],
        "target_point_next_x_m": a["target_point_next"][0], "target_point_next_y_m": a["target_point_next"][1],
        "front_vehicle_id": fv["id"] if fv else None, "front_vehicle_distance_m": dist, "front_vehicle_speed_mps": fspeed,
        "headway_s": dist / speed if fv and speed > 0.5 else None,
        "ttc_s": dist / (speed - fspeed) if fv and speed - fspeed > 0.1 else None,
        "speed_minus_expert_mps": speed - a["expert"]["target_speed"],
    }


def actor_rows(a):
    yaw = math.radians(a["rotation"][2])
    ex, ey = a["location"][0], a["location"][1]
    rows = []
    for kind, key in (("vehicle", "other_vehicles"), ("walker", "walkers"), ("static", "static_objects")):
        for o in a.get(key, []):
            loc, v = o["transform"]["location"], o["velocity"]
            dx, dy = loc["x"] - ex, loc["y"] - ey
            rows.append({
                "frame": a["frame"], "actor_id": o["id"], "kind": kind, "type": o["type"],
                "x_m": loc["x"], "y_m": loc["y"], "z_m": loc["z"], "yaw_deg": o["transform"]["rotation"]["yaw"],
                "vx_mps": v["x"], "vy_mps": v["y"], "vz_mps": v["z"], "speed_mps": math.sqrt(v["x"] ** 2 + v["y"] ** 2 + v["z"] ** 2),
                "rel_x_m": dx * math.cos(yaw) + dy * math.sin(yaw), "rel_y_m": -dx * math.sin(yaw) + dy * math.cos(yaw),
                "distance_m": math.sqrt(dx * dx + dy * dy),
            })
    return rows


def signal_rows(a):
    rows = [{"frame": a["frame"], "signal_id": l["id"], "kind": "traffic_light", "state": l["state"], "distance_m": l["distance"], "affects_ego": l["affects_ego"]} for l in a["traffic_lights"]]
    rows += [{"frame": a["frame"], "signal_id": s["id"], "kind": "stop_sign", "state": None, "distance_m": s["distance"], "affects_ego": s["affects_ego"]} for s in a["stop_signs"]]
    return rows


def main(raw, out):
    frames_total = 0
    routes = os.path.join(raw, "routes")
    for d in sorted(os.listdir(routes)):
        for r in sorted(os.listdir(os.path.join(routes, d))):
            anno = os.path.join(routes, d, r, "anno")
            frames, actors, signals = [], [], []
            for name in sorted(os.listdir(anno)):
                with open(os.path.join(anno, name)) as f:
                    a = json.load(f)
                frames.append(frame_row(a))
                actors.extend(actor_rows(a))
                signals.extend(signal_rows(a))
            for table, rows in (("frames", frames), ("actors", actors), ("signals", signals)):
                part = os.path.join(out, table, f"driver_id={d}", f"route_id={r}")
                os.makedirs(part, exist_ok=True)
                pq.write_table(pa.Table.from_pylist(rows), os.path.join(part, "part-0.parquet"), compression="zstd")
            frames_total += len(frames)
    print(frames_total)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
