"""`import pdd` (the maturin package in python/): each stage equal to the CLI's --json on the
same inputs, Dataset tables equal to pyarrow's reading of the same files, and a trained
policy deciding exactly as `pdd sim` did from the observations it traced.

Skipped where the package is not installed, unless PDD_REQUIRE_PACKAGE=1 (CI)."""
import json
import math
import os
import pathlib
import subprocess
import sys

import pytest

from conftest import PDD

try:
    import pdd
except ImportError:  # pragma: no cover - CI installs it
    if os.environ.get("PDD_REQUIRE_PACKAGE") == "1":
        raise
    pytest.skip("the pdd package is not installed (pip install ./python)", allow_module_level=True)

import pyarrow as pa
import pyarrow.parquet as pq

# Report fields that differ between two runs of the same stage on the same inputs.
# (splits_sha256: the split file names the dataset's folder, cli/ or py/.)
VOLATILE = {"splits_sha256", "elapsed_s", "frames_per_s", "seconds", "out", "dataset", "report", "run_dir", "path", "steps_per_s"}


def scrub(v, tmp):
    """`v` without timings, and with the run's folder names made relative."""
    if isinstance(v, dict):
        return {k: scrub(x, tmp) for k, x in v.items() if k not in VOLATILE and not k.endswith("_seconds") and not k.endswith("_per_s")}
    if isinstance(v, list):
        return [scrub(x, tmp) for x in v]
    if isinstance(v, str):
        return v.replace(str(tmp / "cli"), "ROOT").replace(str(tmp / "py"), "ROOT")
    return v


def cli(*args):
    out = subprocess.run([PDD, *map(str, args), "--json"], check=False, capture_output=True, text=True)
    assert out.returncode in (0, 1), out.stderr
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def both(tmp_path_factory):
    """The same stages run by the CLI (under cli/) and by the package (under py/): their reports."""
    tmp = tmp_path_factory.mktemp("stages")
    reports = {}
    for side in ("cli", "py"):
        d = tmp / side
        d.mkdir()
        synth_args = dict(out=d / "raw", drivers=3, duration_scale=0.2, image_width=32, image_height=16)
        steps = [
            ("synth", (), synth_args),
            ("convert", (d / "raw",), dict(out=d / "ds")),
            ("validate", (d / "ds",), {}),
            ("stats", (d / "ds",), dict(out=d / "stats")),
            ("split", (d / "ds",), dict(out=d / "splits.json", ood=1)),
            ("cluster", (d / "ds",), dict(splits=d / "splits.json", out=d / "clusters", k=2)),
            ("align_score", (), dict(clusters=d / "clusters", dataset=d / "ds", out=d / "align")),
            ("export", (d / "ds",), dict(splits=d / "splits.json", out=d / "shards", window=3, stride=2, format="parquet")),
        ]
        for stage, args, kwargs in steps:
            if side == "py":
                reports[(side, stage)] = getattr(pdd, stage)(*args, **kwargs)
            else:
                flags = []
                for k, v in kwargs.items():
                    flags += [f"--{k.replace('_', '-')}", v]
                reports[(side, stage)] = cli(stage.replace("_", "-"), *args, *flags)
    return tmp, reports


@pytest.mark.parametrize("stage", ["synth", "convert", "validate", "stats", "split", "cluster", "align_score", "export"])
def test_each_stage_reports_what_the_cli_reports(both, stage):
    tmp, reports = both
    py, ref = scrub(reports[("py", stage)], tmp), scrub(reports[("cli", stage)], tmp)
    assert py == ref
    assert py, "a report with something in it"


def test_the_stages_write_the_same_bytes_as_the_cli(both):
    tmp, _ = both
    for f in ["splits.json", "stats/route_stats.parquet", "ds/routes.parquet", "ds/frames/driver_id=D01/route_id=R01/part-0.parquet", "clusters/clusters.json", "align/align_score.json"]:
        a, b = tmp / "cli" / f, tmp / "py" / f
        assert a.is_file(), f
        # Files that name their inputs name cli/ or py/.
        assert a.read_bytes().replace(b"/cli/", b"/py/") == b.read_bytes(), f


def test_a_bad_parameter_names_its_field(both):
    tmp, _ = both
    ds = tmp / "py" / "ds"
    with pytest.raises(pdd.PddError) as e:
        pdd.split(ds, out=tmp / "x.json", ood="three")
    assert e.value.field == "ood" and "--ood" in str(e.value)
    with pytest.raises(pdd.PddError) as e:
        pdd.stats(ds, out=tmp / "s2", stop_sped_mps=0.5)
    assert e.value.field == "stop_sped_mps" and "stop_speed_mps" in str(e.value), str(e.value)
    # The library's own checks come back as the CLI prints them.
    out = subprocess.run([PDD, "split", str(ds), "--out", str(tmp / "y.json"), "--ood", "9"], capture_output=True, text=True)
    assert out.returncode == 2
    with pytest.raises(pdd.PddError) as e:
        pdd.split(ds, out=tmp / "y.json", ood=9)
    assert out.stderr.strip() == f"error: {e.value}"
    # A missing input names its path.
    with pytest.raises(pdd.PddError) as e:
        pdd.stats(tmp / "nowhere", out=tmp / "s3")
    assert "nowhere" in str(e.value)


def test_progress_reaches_a_callback(both):
    tmp, _ = both
    seen = []
    pdd.stats(tmp / "py" / "ds", out=tmp / "s4", progress=lambda m, p, n: seen.append(m))
    # The bar is sampled every 100 ms, so a phase shorter than that may pass unseen; the
    # phases seen come in the stage's order, and the state at the end always arrives.
    phases = ["reading frames", "comfort and efficiency per route", "aggregating", "feature statistics"]
    assert seen and seen[-1] == phases[-1], seen
    assert [phases.index(m) for m in seen] == sorted(phases.index(m) for m in seen), seen
    counts = []
    pdd.convert(tmp / "py" / "raw", out=tmp / "ds2", progress=lambda m, p, n: counts.append((p, n)))
    assert counts[-1][0] == counts[-1][1] == 60, counts
    # An error in the callback is raised once the stage has finished.
    def fail(m, p, n):
        raise RuntimeError("callback")

    with pytest.raises(RuntimeError):
        pdd.stats(tmp / "py" / "ds", out=tmp / "s5", progress=fail)


def test_dataset_tables_are_pyarrows_reading_of_the_same_files(both):
    tmp, _ = both
    root = tmp / "py" / "ds"
    ds = pdd.Dataset(root)
    routes = pq.read_table(root / "routes.parquet")
    assert ds.routes().equals(routes)
    assert ds.drivers().equals(pq.read_table(root / "drivers.parquet"))
    keys = sorted(zip(routes.column("driver_id").to_pylist(), routes.column("route_id").to_pylist()))
    assert ds.driver_ids() == sorted({d for d, _ in keys})

    def expected(table, pairs):
        parts = []
        for d, r in pairs:
            f = root / table / f"driver_id={d}" / f"route_id={r}" / "part-0.parquet"
            if f.exists():
                t = pq.ParquetFile(f).read()  # the file alone (read_table may add its path's hive keys)
                t = t.append_column(pa.field("driver_id", pa.string(), nullable=False), pa.array([d] * t.num_rows, pa.string()))
                parts.append(t.append_column(pa.field("route_id", pa.string(), nullable=False), pa.array([r] * t.num_rows, pa.string())))
        return pa.concat_tables(parts)

    driver, route = keys[1]
    for table in ["frames", "actors", "signals"]:
        one = getattr(ds, table)(driver=driver, route=route)
        assert one.equals(expected(table, [(driver, route)]), check_metadata=False), table
    frames = ds.frames()
    assert frames.equals(expected("frames", keys), check_metadata=False)
    assert frames.num_rows == ds.manifest["counts"]["frames"]
    mine = ds.frames(driver=driver)
    assert set(mine.column("driver_id").to_pylist()) == {driver}
    assert mine.num_rows == sum(expected("frames", [k]).num_rows for k in keys if k[0] == driver)
    # The partitions' own columns match pyarrow's hive reading of the table.
    import pyarrow.dataset as pads

    hive = pads.dataset(str(root / "frames"), format="parquet", partitioning="hive").to_table()
    assert sorted(hive.column("speed_mps").to_pylist()) == sorted(frames.column("speed_mps").to_pylist())
    drivers = ds.drivers()
    texts = dict(zip(drivers.column("driver_id").to_pylist(), drivers.column("profile_text").to_pylist()))
    assert texts[driver] and ds.profile_text(driver) == texts[driver]
    with pytest.raises(pdd.PddError) as e:
        ds.frames(driver=driver.lower() + "x")
    assert "no driver" in str(e.value)
    with pytest.raises(pdd.PddError) as e:
        pdd.Dataset(tmp / "py" / "raw")
    assert "not a pdd dataset" in str(e.value)


TINY = """
[synth]
drivers = 4
duration_scale = 0.2
image_width = 32
image_height = 16
[split]
ood = 1
[cluster]
k = 2
[encoders.model]
embedding_dim = 16
[encoders.model.text]
d_model = 16
layers = 1
heads = 2
ff = 32
[encoders.model.route]
d_model = 16
layers = 1
heads = 2
ff = 32
window = 4
stride = 2
[encoders.model.train]
epochs = 2
warmup_steps = 5
[policy.model]
variants = ["dmw", "style-label"]
hidden = 16
[policy.model.bc]
epochs = 1
[policy.model.grpo]
steps = 20
eval_every = 10
batch_states = 32
[policy_eval]
enabled = false
[study]
enabled = false
"""


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    """A tiny pipeline run by pdd.pipeline_run (through the policy's training), and a traced
    `pdd sim` episode of its dmw variant on a test route of an ID driver."""
    tmp = tmp_path_factory.mktemp("policy")
    run = tmp / "run"
    config = tmp / "pdd.toml"
    config.write_text(f'run_dir = "{run}"\n' + TINY)
    report = pdd.pipeline_run(config=config)
    splits = json.loads((run / "split" / "splits.json").read_text())
    driver, route = splits["id_drivers"][0], splits["test_routes"][0]
    trace = tmp / "trace.json"
    out = subprocess.run(
        [PDD, "sim", str(run / "dataset"), "--driver", driver, "--route", route, "--policy", str(run / "policy"), "--variant", "dmw",
         "--embeddings", str(run / "embeddings"), "--trace", str(trace), "--json"],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    steps = json.loads(trace.read_text())["steps"]
    return run, report, driver, route, steps


def test_pipeline_run_reports_every_stage(trained):
    run, report, *_ = trained
    ran = {s["stage"]: s["status"] for s in report["stages"]}
    assert ran["policy-train"] == "ran" and ran["embed"] == "ran", ran
    assert (run / "policy" / "dmw" / "model.safetensors").is_file()


def test_the_policy_decides_as_pdd_sim_did(trained):
    run, _, driver, _, steps = trained
    assert len(steps) >= 100, len(steps)
    policy = pdd.Policy.load(run / "policy", variant="dmw", embeddings=run / "embeddings")
    assert policy.variant == "dmw" and policy.image_size is None
    for s in steps:
        throttle, brake, steer, cell = policy.decide(s["observation"], driver)
        assert abs(throttle - s["throttle"]) <= 1e-6 and abs(brake - s["brake"]) <= 1e-6 and abs(steer - s["steer"]) <= 1e-6, s["step"]
        assert cell == s["cell"], s["step"]
    batch = policy.decide_batch([s["observation"] for s in steps], driver)
    assert [b[3] for b in batch] == [s["cell"] for s in steps]
    assert max(abs(b[0] - s["throttle"]) + abs(b[1] - s["brake"]) + abs(b[2] - s["steer"]) for b, s in zip(batch, steps)) <= 1e-6


def test_a_perturbed_observation_changes_the_decision(trained):
    run, _, driver, _, steps = trained
    policy = pdd.Policy.load(run / "policy", variant="dmw", embeddings=run / "embeddings")
    # A traced frame at 6 m/s with nothing around (the tiny PDD's episode may wait behind an
    # obstacle from its start, where the safety layer holds every decision at a stop).
    frame = steps[len(steps) // 2]["observation"]
    clear = dict(frame, speed_mps=6.0, front_vehicle=None, actors=[], light=None)
    base = policy.decide(clear, driver)
    obs = dict(clear, target_point=[clear["target_point"][0], clear["target_point"][1] + 3.0])
    assert abs(policy.decide(obs, driver)[2] - base[2]) > 1e-3, "the route target point steers"
    red = dict(clear, light={"distance_m": 8.0, "state": "red"})
    assert policy.decide(red, driver) != base, "a red light ahead is read"
    # Unknown values may be NaN or None alike.
    nan = dict(clear, expert_target_mps=math.nan)
    assert policy.decide(nan, driver) == policy.decide(dict(nan, expert_target_mps=None), driver)


def test_policy_errors_name_the_field_and_the_path(trained, tmp_path):
    run, _, driver, _, steps = trained
    with pytest.raises(pdd.PddError) as e:
        pdd.Policy.load(tmp_path / "no-policy", variant="dmw", embeddings=run / "embeddings")
    assert e.value.field == "policy_dir" and str(tmp_path / "no-policy") in str(e.value)
    with pytest.raises(pdd.PddError) as e:
        pdd.Policy.load(run / "policy", variant="dmw")
    assert e.value.field == "embeddings"
    with pytest.raises(pdd.PddError) as e:
        pdd.Policy.load(run / "policy", variant="drive-my-way")
    assert e.value.field == "variant"
    policy = pdd.Policy.load(run / "policy", variant="style-label")
    with pytest.raises(pdd.PddError) as e:
        policy.decide(dict(steps[0]["observation"], speed_mps="fast"), driver)
    assert e.value.field == "speed_mps", str(e.value)
    with pytest.raises(pdd.PddError) as e:
        policy.decide(dict(steps[0]["observation"], light={"distance_m": 3.0, "state": "blue"}), driver)
    assert "blue" in str(e.value)
    # The style label follows the instruction, or the style given.
    calm = policy.decide(steps[0]["observation"], driver, instruction="Please drive calmly and carefully.", style="conservative")
    assert len(calm) == 4
    with pytest.raises(pdd.PddError) as e:
        policy.decide(steps[0]["observation"], driver, instruction="Hurry.", style="reckless")
    assert e.value.field == "style" and "conservative" in str(e.value), str(e.value)


# The CARLA agent under the stand-in `carla`, `leaderboard` and `srunner` modules.
AGENT_DIR = pathlib.Path(__file__).resolve().parents[2] / "examples" / "carla_agent"
STANDIN = pathlib.Path(__file__).resolve().parent / "carla_standin"


@pytest.fixture(scope="module")
def agent_module():
    sys.path[:0] = [str(STANDIN), str(AGENT_DIR)]
    try:
        import carla  # noqa: F401  (the stand-in)
        import pdd_agent
    finally:
        del sys.path[:2]
    assert pdd_agent.carla.__file__.startswith(str(STANDIN))
    return pdd_agent


def first_long_episode(run, policy, tmp, camera=False, world="replay", frames_at_least=100):
    """`pdd sim` of `policy`'s dmw variant in the log replay (the world a CARLA agent's rules
    follow; or `world`) with a trace (and, with `camera`, the camera frames): the first route
    of the ID drivers whose episode lasts `frames_at_least` frames (the tiny policies collide
    on many)."""
    splits = json.loads((run / "split" / "splits.json").read_text())
    routes = pq.read_table(run / "dataset" / "routes.parquet")
    keys = sorted(zip(routes.column("driver_id").to_pylist(), routes.column("route_id").to_pylist()))
    for driver, route in [k for k in keys if k[0] in splits["id_drivers"]][:40]:
        trace, frames = tmp / f"{driver}-{route}.json", tmp / f"{driver}-{route}.camera"
        out = subprocess.run(
            [PDD, "sim", str(run / "dataset"), "--driver", driver, "--route", route, "--world", world, "--policy", str(policy),
             "--variant", "dmw", "--embeddings", str(run / "embeddings"), "--trace", str(trace), *(["--trace-camera", str(frames)] if camera else [])],
            capture_output=True, text=True,
        )
        assert out.returncode == 0, out.stderr
        t = json.loads(trace.read_text())
        if len(t["steps"]) >= frames_at_least:
            return driver, route, t, frames
    pytest.fail(f"no route of {frames_at_least} frames in the {world} world")


@pytest.fixture(scope="module")
def replay_trace(trained, tmp_path_factory):
    run, *_ = trained
    driver, route, trace, _ = first_long_episode(run, run / "policy", tmp_path_factory.mktemp("replay"))
    return driver, route, trace


def serve(carla, provider, world, dt, camera=None):
    """The stand-in world of one traced frame (`camera`: its BGRA camera image)."""
    e = world["ego"]
    hero = carla.Vehicle(0, "vehicle.lincoln.mkz_2020", carla.Transform(carla.Location(e["x_m"], e["y_m"], 0.0), carla.Rotation(yaw=math.degrees(e["yaw_rad"]))),
                         velocity=carla.Vector3D(e["speed_mps"] * math.cos(e["yaw_rad"]), e["speed_mps"] * math.sin(e["yaw_rad"]), 0.0),
                         speed_limit=world["speed_limit_kmh"] or 0.0)
    prefix = {"vehicle": "vehicle.audi.a2", "walker": "walker.pedestrian.0001", "static": "static.prop.constructioncone"}
    actors = [hero]
    for a in world["actors"]:
        actors.append(carla.Actor(a["id"] + 1000, prefix[a["kind"]], carla.Transform(carla.Location(a["x_m"], a["y_m"], 0.0), carla.Rotation(yaw=math.degrees(a["yaw_rad"]))),
                                  velocity=carla.Vector3D(a["speed_mps"] * math.cos(a["yaw_rad"]), a["speed_mps"] * math.sin(a["yaw_rad"]), 0.0),
                                  extent=carla.Vector3D(a["length_m"] / 2, a["width_m"] / 2, 0.8)))
    for light in world["lights"]:
        state = getattr(carla.TrafficLightState, light["state"].capitalize())
        actors.append(carla.TrafficLight(light["id"] + 5000, state, [carla.Location(light["x_m"], light["y_m"], 0.0)]))
    for s in world["stop_signs"]:
        actors.append(carla.Actor(s["id"] + 9000, "traffic.stop", carla.Transform(carla.Location(s["x_m"], s["y_m"], 0.0))))
    provider.world = carla.World(actors, dt)
    provider.map = carla.Map("Carla/Maps/Town12", bool(world["is_junction"]))
    provider.hero = hero
    return {"speed": (0, {"speed": e["speed_mps"]}), "imu": (0, [0.0, 0.0, 9.81, 0.0, 0.0, 0.0, 0.0]), "rgb_front": (0, camera)}


def drive_agent(agent_module, trace, config, perturb=None, camera=None, thumbnails=None):
    """The agent through the traced frames (`camera(k)`: frame k's BGRA camera image); its
    controls, one per frame (and in `thumbnails` the thumbnails it handed the policy)."""
    carla, provider = agent_module.carla, agent_module.CarlaDataProvider
    agent = agent_module.PddAgent("localhost", 2000)
    agent.setup(str(config))
    if thumbnails is not None:
        decide = agent.policy.decide

        def spy(obs, *args):
            thumbnails.append(obs.get("thumbnail"))
            return decide(obs, *args)

        agent.policy.decide = spy
    agent.set_global_plan([], [(carla.Transform(carla.Location(x, y, 0.0)), None) for x, y in trace["route_m"]])
    controls, t = [], 0.0
    for k, step in enumerate(trace["steps"]):
        world = step["world"]
        t = t + world["dt_s"] if k else 0.0
        data = serve(carla, provider, world, world["dt_s"], camera(k) if camera else None)
        if perturb is not None and k == perturb:
            data["speed"] = (0, {"speed": world["ego"]["speed_mps"] + 4.0})
        c = agent.run_step(data, t)
        controls.append((c.throttle, c.brake, c.steer))
    agent.destroy()
    return controls


def agent_config(path, run, policy, driver, route, out_dir):
    """The agent's configuration file at `path`: `policy`'s dmw variant for `driver` on `route`."""
    scenario = dict(zip(*[pq.read_table(run / "dataset" / "routes.parquet").column(c).to_pylist() for c in ("route_id", "scenario")]))[route]
    path.write_text(json.dumps({"policy_dir": str(policy), "variant": "dmw", "embeddings": str(run / "embeddings"), "driver": driver,
                                "out_dir": str(out_dir), "route_id": route, "scenario": scenario}))
    return path


def test_the_carla_agent_drives_as_pdd_sim_did(trained, replay_trace, agent_module, tmp_path):
    run = trained[0]
    driver, route, replay_trace = replay_trace
    steps = replay_trace["steps"]
    assert len(steps) >= 100, len(steps)
    out = tmp_path / "runs"

    def config(name, out_dir):
        return agent_config(tmp_path / name, run, run / "policy", driver, route, out_dir)

    controls = drive_agent(agent_module, replay_trace, config("agent.json", out))
    worst = max(abs(a - b) for c, s in zip(controls, steps) for a, b in zip(c, (s["throttle"], s["brake"], s["steer"])))
    assert worst <= 1e-6, worst
    assert any(s["observation"]["front_vehicle"] for s in steps) and any(s["observation"]["actors"] for s in steps)
    # A wrong speedometer reading changes the decision.
    k = next(i for i, s in enumerate(steps) if i > 10 and s["observation"]["speed_mps"] > 2.0)
    changed = drive_agent(agent_module, replay_trace, config("perturbed.json", tmp_path / "perturbed"), perturb=k)
    assert max(abs(a - b) for a, b in zip(changed[k], controls[k])) > 1e-3
    assert changed[:k] == controls[:k]
    # Its log converts as a DMW roll-out and scores with align-score.
    log = json.loads((out / driver / route / "metric" / "metric_info.json").read_text())
    assert len(log) == len(steps)
    ds = tmp_path / "rollouts"
    conv = subprocess.run([PDD, "convert", str(out), "--source", "dmw-metric", "--out", str(ds), "--json"], capture_output=True, text=True)
    assert conv.returncode in (0, 1), conv.stderr
    assert json.loads(conv.stdout)["counts"]["routes"] == 1
    frames = pq.read_table(ds / "frames" / f"driver_id={driver}" / f"route_id={route}" / "part-0.parquet")
    assert frames.num_rows == len(steps)
    logged = [s["throttle"] for s in steps]
    assert max(abs(a - b) for a, b in zip(frames.column("throttle").to_pylist(), logged)) <= 1e-9
    align = subprocess.run([PDD, "align-score", "--clusters", str(run / "clusters"), "--dataset", str(run / "dataset"), "--rollouts", str(ds),
                            "--out", str(tmp_path / "align"), "--json"], capture_output=True, text=True)
    assert align.returncode == 0, align.stderr
    report = json.loads(align.stdout)
    scored = [d for s in report["sources"] for d in s["drivers"] if d.get("driver_id") == driver and d.get("rollouts")]
    assert scored, report["sources"]


# A variant that reads the camera: trained by `pdd policy train` on the tiny run's dataset.
IMAGE_POLICY = """
variants = ["dmw"]
inputs = ["state", "image"]
image_size = [16, 8]
hidden = 16
[bc]
epochs = 1
[grpo]
steps = 20
eval_every = 10
batch_states = 32
"""


@pytest.fixture(scope="module")
def image_trace(trained, tmp_path_factory):
    """An image policy (16x8 thumbnails of the 32x16 camera) and a log-replay episode of it of
    100 frames, traced with its camera frames."""
    run, *_ = trained
    tmp = tmp_path_factory.mktemp("image")
    (tmp / "image.toml").write_text(IMAGE_POLICY)
    policy = tmp / "policy"
    out = subprocess.run(
        [PDD, "policy", "train", str(run / "dataset"), "--embeddings", str(run / "embeddings"), "--augment", str(run / "augment"),
         "--splits", str(run / "split" / "splits.json"), "--config", str(tmp / "image.toml"), "--out", str(policy)],
        capture_output=True, text=True,
    )
    assert out.returncode == 0, out.stderr
    driver, route, trace, frames = first_long_episode(run, policy, tmp, camera=True)
    return policy, driver, route, trace, frames


def camera_frame(frames, step):
    """The camera frame `pdd sim --trace-camera` wrote for `step`, HxWx3 RGB."""
    import numpy as np
    from PIL import Image

    with Image.open(frames / f"{step:05d}.png") as im:
        assert im.mode == "RGB" and im.size == (32, 16), (im.mode, im.size)
        return np.asarray(im)


def test_an_image_policy_decides_as_pdd_sim_did_from_the_camera(trained, image_trace):
    import numpy as np

    run = trained[0]
    policy_dir, driver, _, trace, frames = image_trace
    steps = trace["steps"]
    policy = pdd.Policy.load(policy_dir, variant="dmw", embeddings=run / "embeddings")
    assert policy.image_size == (16, 8)
    assert sorted(p.name for p in frames.iterdir()) == [f"{s['step']:05d}.png" for s in steps]
    seen = []
    for s in steps:
        thumb = np.array(s["thumbnail"], dtype=np.uint8).reshape(8, 16, 3)
        # The thumbnail pdd.Policy makes of the camera frame is the one the simulator's policy read.
        made = policy.thumbnail(camera_frame(frames, s["step"]))
        assert made.shape == (8, 16, 3) and made.dtype == np.uint8
        assert np.array_equal(made, thumb), s["step"]
        throttle, brake, steer, cell = policy.decide(dict(s["observation"], thumbnail=thumb), driver)
        assert abs(throttle - s["throttle"]) <= 1e-6 and abs(brake - s["brake"]) <= 1e-6 and abs(steer - s["steer"]) <= 1e-6, s["step"]
        assert cell == s["cell"], s["step"]
        seen.append(thumb)
    assert len({t.tobytes() for t in seen}) > len(seen) // 2, "the camera's view changes along the route"
    batch = policy.decide_batch([dict(s["observation"], thumbnail=t) for s, t in zip(steps, seen)], driver)
    assert [b[3] for b in batch] == [s["cell"] for s in steps]
    assert max(abs(b[0] - s["throttle"]) + abs(b[1] - s["brake"]) + abs(b[2] - s["steer"]) for b, s in zip(batch, steps)) <= 1e-6
    # The image is read: another view changes decisions; a missing one is refused.
    moved = [policy.decide(dict(s["observation"], thumbnail=255 - t), driver) for s, t in zip(steps, seen)]
    assert max(abs(a - b) for m, o in zip(moved, batch) for a, b in zip(m[:3], o[:3])) > 1e-3
    with pytest.raises(pdd.PddError) as e:
        policy.decide(steps[0]["observation"], driver)
    assert "thumbnail" in str(e.value), str(e.value)
    with pytest.raises(pdd.PddError) as e:
        policy.decide(dict(steps[0]["observation"], thumbnail=seen[0][:4]), driver)
    assert "thumbnail" in str(e.value), str(e.value)


def test_the_carla_agent_drives_an_image_policy_from_its_camera(trained, image_trace, agent_module, tmp_path):
    import numpy as np

    run = trained[0]
    policy_dir, driver, route, trace, frames = image_trace
    steps = trace["steps"]

    def bgra(k):
        """Frame k as CARLA's camera hands it over: BGRA, HxWx4."""
        rgb = camera_frame(frames, steps[k]["step"])
        return np.concatenate([rgb[:, :, ::-1], np.full(rgb.shape[:2] + (1,), 255, np.uint8)], axis=2)

    config = agent_config(tmp_path / "agent.json", run, policy_dir, driver, route, tmp_path / "runs")
    handed = []
    controls = drive_agent(agent_module, trace, config, camera=bgra, thumbnails=handed)
    assert len(controls) == len(steps) >= 100
    worst = max(abs(a - b) for c, s in zip(controls, steps) for a, b in zip(c, (s["throttle"], s["brake"], s["steer"])))
    assert worst <= 1e-6, worst
    # The policy read, through the agent, the thumbnails the simulator's policy read.
    assert len(handed) == len(steps)
    assert all(t is not None and t.tobytes() == bytes(s["thumbnail"]) for t, s in zip(handed, steps))
    # CARLA's channel order matters: RGB handed over as if BGRA gives other thumbnails and
    # other controls (beyond the tolerance above).
    swapped_seen = []
    swapped = drive_agent(agent_module, trace, agent_config(tmp_path / "swapped.json", run, policy_dir, driver, route, tmp_path / "swapped"),
                          camera=lambda k: np.ascontiguousarray(bgra(k)[:, :, [2, 1, 0, 3]]), thumbnails=swapped_seen)
    assert sum(a.tobytes() != b.tobytes() for a, b in zip(swapped_seen, handed)) > len(handed) // 2
    assert max(abs(a - b) for c, d in zip(swapped, controls) for a, b in zip(c, d)) > 1e-6


def test_trace_camera_refuses_what_has_no_camera_frames(trained, tmp_path):
    run, _, driver, route, _ = trained
    out = subprocess.run(
        [PDD, "sim", str(run / "dataset"), "--driver", driver, "--route", route, "--world", "replay", "--policy", str(run / "policy"),
         "--variant", "dmw", "--embeddings", str(run / "embeddings"), "--trace-camera", str(tmp_path / "cam")],
        capture_output=True, text=True,
    )
    assert out.returncode == 2 and "trace_camera" in out.stderr and "reads no images" in out.stderr, out.stderr
    assert not (tmp_path / "cam").exists() and not (tmp_path / "cam.partial").exists()


def test_the_synthetic_worlds_camera_frames_make_its_thumbnails(trained, image_trace, tmp_path):
    import numpy as np

    run = trained[0]
    policy_dir = image_trace[0]
    # The first route whose synthetic-world episode outlasts ten frames (the log replay's
    # long episode can collide early here: the tiny image policy meets another scene).
    driver, _, trace, frames = first_long_episode(run, policy_dir, tmp_path, camera=True, world="synthetic", frames_at_least=11)
    steps = trace["steps"]
    policy = pdd.Policy.load(policy_dir, variant="dmw", embeddings=run / "embeddings")
    assert len(steps) > 10 and len(list(frames.iterdir())) == len(steps)
    for s in steps:
        made = policy.thumbnail(camera_frame(frames, s["step"]))
        assert made.tobytes() == bytes(s["thumbnail"]), s["step"]
        decided = policy.decide(dict(s["observation"], thumbnail=made), driver)
        assert max(abs(a - b) for a, b in zip(decided[:3], (s["throttle"], s["brake"], s["steer"]))) <= 1e-6, s["step"]
    assert not np.array_equal(camera_frame(frames, steps[0]["step"]), camera_frame(frames, steps[-1]["step"]))
