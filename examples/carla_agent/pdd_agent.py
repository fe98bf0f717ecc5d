"""A CARLA Leaderboard 2.0 agent driving a policy trained by ``pdd policy train``.

Configured by a small JSON file (``path_to_conf_file``; see ``agent.example.json``)::

    {"policy_dir": "run/policy", "variant": "dmw", "embeddings": "run/embeddings",
     "driver": "D03", "instruction": null, "style": null,
     "out_dir": "pdd-agent-runs", "route_id": null, "scenario": null}

Each decision (at PDD's 5 Hz; the controls are held between the simulator's ticks) reads the
sensors and the world, hands them to ``pdd.Observer`` (the route's path from the leaderboard's
dense global plan; the front vehicle, the target points, the surroundings and the stop-sign
account by ``pdd sim``'s rules), asks ``pdd.Policy`` for the controls and returns a
``carla.VehicleControl``. Every decision step is logged in the shape of DMW's logger
(``OUT_DIR/<driver>/<route>/metric/metric_info.json`` with a ``route.json`` beside it), so
``pdd convert --source dmw-metric`` and ``pdd align-score`` score the roll-outs.
"""

import json
import math
import os
import pathlib

import carla
from leaderboard.autoagents import autonomous_agent
from srunner.scenariomanager.carla_data_provider import CarlaDataProvider

import pdd

# PDD's front camera (the paper's appendix: 1024x512, 110° field of view) at the mount of
# pdd's synthetic camera (1.5 m ahead of the centre, 2.0 m up).
CAMERA = {"type": "sensor.camera.rgb", "x": 1.5, "y": 0.0, "z": 2.0, "roll": 0.0, "pitch": 0.0, "yaw": 0.0,
          "width": 1024, "height": 512, "fov": 110, "id": "rgb_front"}
# PDD's logging rate: the policy decides at it, as it was trained.
DECISION_HZ = 5.0
# Actors farther than this from the ego are not passed on (m; pdd sees none beyond 80 m).
ACTOR_RANGE_M = 100.0
KINDS = (("vehicle.", "vehicle"), ("walker.", "walker"), ("static.", "static"))


def get_entry_point():
    return "PddAgent"


def _wrap(a):
    return (a + math.pi) % (2.0 * math.pi) - math.pi


def _xyz(v):
    return {"x": v.x, "y": v.y, "z": v.z}


class PddAgent(autonomous_agent.AutonomousAgent):
    """Drives ``pdd.Policy`` from the PDD camera, the speedometer, the IMU and the world."""

    def setup(self, path_to_conf_file, route_index=None):
        self.track = autonomous_agent.Track.SENSORS
        with open(path_to_conf_file) as f:
            cfg = json.load(f)
        unknown = set(cfg) - {"policy_dir", "variant", "embeddings", "driver", "instruction", "style", "out_dir", "route_id", "scenario"}
        if unknown:
            raise ValueError(f"{path_to_conf_file}: unknown keys {sorted(unknown)}")
        for key in ("policy_dir", "driver"):
            if not cfg.get(key):
                raise ValueError(f"{path_to_conf_file}: `{key}` is required")
        self.policy = pdd.Policy.load(cfg["policy_dir"], variant=cfg.get("variant", "dmw"), embeddings=cfg.get("embeddings"))
        self.driver = cfg["driver"]
        self.instruction = cfg.get("instruction")
        self.style = cfg.get("style")
        self.route_id = cfg.get("route_id") or (f"route{route_index}" if route_index is not None else "route")
        self.scenario = cfg.get("scenario") or ""
        self.out = pathlib.Path(cfg.get("out_dir") or os.environ.get("SAVE_PATH", "pdd-agent-runs")) / self.driver / self.route_id
        self.observer = None
        self.dense_plan = None
        self.steps = {}
        self.control = None
        self.tick = 0
        self.last_decision_t = None
        self.yaw = None

    def sensors(self):
        return [
            dict(CAMERA),
            {"type": "sensor.speedometer", "reading_frequency": 20, "id": "speed"},
            {"type": "sensor.other.imu", "x": 0.0, "y": 0.0, "z": 0.0, "roll": 0.0, "pitch": 0.0, "yaw": 0.0, "sensor_tick": 0.05, "id": "imu"},
        ]

    def set_global_plan(self, global_plan_gps, global_plan_world_coord):
        # The base class keeps a plan downsampled for the leaderboard's checks; the path needs the dense one.
        self.dense_plan = [(t.location.x, t.location.y) for t, _ in global_plan_world_coord]
        super().set_global_plan(global_plan_gps, global_plan_world_coord)

    def _ticks_per_decision(self):
        delta = CarlaDataProvider.get_world().get_settings().fixed_delta_seconds or (1.0 / 20.0)
        return max(1, int(round(1.0 / (DECISION_HZ * delta))))

    def run_step(self, input_data, timestamp):
        tick, self.tick = self.tick, self.tick + 1
        if self.control is not None and tick % self._ticks_per_decision() != 0:
            return self.control
        if self.observer is None:
            plan = self.dense_plan or [(t.location.x, t.location.y) for t, _ in self._global_plan_world_coord]
            self.observer = pdd.Observer(plan)
        frame, extra = self._world_frame(input_data, timestamp)
        obs = self.observer.observe(frame)
        if self.policy.image_size is not None:
            obs["thumbnail"] = self._thumbnail(input_data["rgb_front"][1])
        throttle, brake, steer, cell = self.policy.decide(obs, self.driver, self.instruction, self.style)
        self.control = carla.VehicleControl(throttle=float(throttle), steer=float(steer), brake=float(brake))
        self._log(frame, obs, extra, (throttle, brake, steer, cell), timestamp)
        return self.control

    def _world_frame(self, input_data, timestamp):
        """The frame ``pdd.Observer`` reads, from the sensors and the world; and what the log
        records beside it."""
        world, hero = CarlaDataProvider.get_world(), CarlaDataProvider.get_hero_actor()
        cmap = CarlaDataProvider.get_map()
        tf = hero.get_transform()
        yaw = math.radians(tf.rotation.yaw)
        # A continuous heading: the yaw rate is its difference over the decision interval.
        self.yaw = yaw if self.yaw is None else self.yaw + _wrap(yaw - self.yaw)
        speed = float(input_data["speed"][1]["speed"])
        dt = 1.0 / DECISION_HZ if self.last_decision_t is None else timestamp - self.last_decision_t
        self.last_decision_t = timestamp
        ego = hero.get_location()
        actors = []
        for a in world.get_actors():
            if a.id == hero.id:
                continue
            kind = next((k for prefix, k in KINDS if a.type_id.startswith(prefix)), None)
            if kind is None:
                continue
            loc = a.get_location()
            if math.hypot(loc.x - ego.x, loc.y - ego.y) > ACTOR_RANGE_M:
                continue
            v, ext = a.get_velocity(), a.bounding_box.extent
            actors.append({"id": a.id, "kind": kind, "x_m": loc.x, "y_m": loc.y, "yaw_rad": math.radians(a.get_transform().rotation.yaw),
                           "speed_mps": math.hypot(v.x, v.y), "length_m": 2.0 * ext.x, "width_m": 2.0 * ext.y})
        lights = []
        for light in world.get_actors().filter("traffic.traffic_light*"):
            state = str(light.get_state()).split(".")[-1].lower()
            for wp in light.get_stop_waypoints():
                p = wp.transform.location
                lights.append({"id": light.id, "x_m": p.x, "y_m": p.y, "state": state})
        stops = []
        for sign in world.get_actors().filter("traffic.stop*"):
            p = cmap.get_waypoint(sign.get_transform().transform(sign.trigger_volume.location)).transform.location
            stops.append({"id": sign.id, "x_m": p.x, "y_m": p.y})
        wp = cmap.get_waypoint(ego)
        limit = hero.get_speed_limit()
        frame = {
            "ego": {"x_m": ego.x, "y_m": ego.y, "yaw_rad": self.yaw, "speed_mps": speed},
            "dt_s": dt,
            "actors": actors,
            "lights": lights,
            "stop_signs": stops,
            "speed_limit_kmh": float(limit) if limit else None,
            "expert_target_mps": None,
            "is_junction": bool(wp.is_junction) if wp is not None else None,
        }
        imu = input_data.get("imu", (None, None))[1]
        extra = {"transform": tf, "velocity": hero.get_velocity(), "imu": imu, "lane": wp}
        return frame, extra

    def _thumbnail(self, bgra):
        import numpy as np

        rgb = np.ascontiguousarray(np.asarray(bgra)[:, :, 2::-1])
        return self.policy.thumbnail(rgb)

    def _log(self, frame, obs, extra, decision, timestamp):
        """One step in the shape of DMW's logger (what ``--source dmw-metric`` reads)."""
        tf, vel, imu, wp = extra["transform"], extra["velocity"], extra["imu"], extra["lane"]
        throttle, brake, steer, cell = decision
        accel = [float(imu[0]), float(imu[1]), float(imu[2])] if imu is not None else [obs["accel_lon_mps2"], obs["accel_lat_mps2"], 0.0]
        gyro = [float(imu[3]), float(imu[4]), float(imu[5])] if imu is not None else [0.0, 0.0, math.radians(obs["yaw_rate_dps"])]
        loc = tf.location
        front = obs.get("front_vehicle")
        self.steps[str(len(self.steps))] = {
            "location": [loc.x, loc.y, loc.z],
            "rotation": [tf.rotation.roll, tf.rotation.pitch, tf.rotation.yaw],
            "velocity": [vel.x, vel.y, vel.z],
            "acceleration": accel,
            "angular_velocity": gyro,
            "speed": frame["ego"]["speed_mps"],
            "timestamp": timestamp,
            "speed_limit": frame["speed_limit_kmh"],
            "distance_to_front_vehicle": front["distance_m"] if front else None,
            "control": {"throttle": throttle, "brake": brake, "steer": steer, "gear": 1, "hand_brake": False, "reverse": False},
            "target_point": obs["target_point"],
            "target_point_next": obs["target_point_next"],
            "residual_cell": cell,
            "other_vehicles": [
                {"id": a["id"], "type": "vehicle", "speed_kmh": a["speed_mps"] * 3.6,
                 "transform": {"location": {"x": a["x_m"], "y": a["y_m"], "z": 0.0}, "rotation": {"roll": 0.0, "pitch": 0.0, "yaw": math.degrees(a["yaw_rad"])}},
                 "velocity": {"x": a["speed_mps"] * math.cos(a["yaw_rad"]), "y": a["speed_mps"] * math.sin(a["yaw_rad"]), "z": 0.0},
                 "bounding_box_extent": {"x": a["length_m"] / 2.0, "y": a["width_m"] / 2.0, "z": 0.8}}
                for a in frame["actors"] if a["kind"] == "vehicle"
            ],
        }
        if wp is not None and hasattr(wp, "lane_id"):
            self.steps[str(len(self.steps) - 1)]["lane_info"] = {"lane_id": int(wp.lane_id), "lane_type": str(wp.lane_type).split(".")[-1],
                                                                  "lane_width": float(wp.lane_width), "is_junction": bool(wp.is_junction)}

    def destroy(self):
        """Writes the roll-out's log (metric/metric_info.json, then route.json)."""
        if not self.steps:
            return
        (self.out / "metric").mkdir(parents=True, exist_ok=True)
        part = self.out / "metric" / "metric_info.json.partial"
        part.write_text(json.dumps(self.steps))
        part.replace(self.out / "metric" / "metric_info.json")
        town = CarlaDataProvider.get_map().name.split("/")[-1] if CarlaDataProvider.get_map() is not None else ""
        meta = {"format": "pdd-raw/1", "driver_id": self.driver, "route_id": self.route_id, "scenario": self.scenario, "scenario_type": "",
                "town": town, "weather": "", "fps": DECISION_HZ, "camera": {"width": CAMERA["width"], "height": CAMERA["height"], "fov_deg": CAMERA["fov"]},
                "has_images": False, "agent": "pdd", "variant": self.policy.variant, "instruction": self.instruction}
        (self.out / "route.json").write_text(json.dumps(meta, indent=1))
        self.steps = {}
