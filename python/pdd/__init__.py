"""``import pdd``: the pdd toolkit from Python.

Stages
    ``pdd.synth``, ``pdd.convert``, ``pdd.validate``, ``pdd.stats``, ``pdd.split``,
    ``pdd.cluster``, ``pdd.align_score``, ``pdd.export`` and ``pdd.pipeline_run`` run the
    stage of the same CLI command. Their arguments are the CLI's: positional ones in the CLI's
    order, flags as keyword arguments named like the flag (``--out`` is ``out=``,
    ``--thumb-width`` is ``thumb_width=``), with the CLI's defaults and checks. A switch takes
    ``True``/``False``, a repeated flag a list, a path any ``os.PathLike``. Each returns the
    stage's report as a dict (what ``--json`` prints). A failure raises ``pdd.PddError`` with
    the CLI's message; its ``field`` names the parameter and ``path`` the file where the error
    names them. The stage runs with the GIL released; its progress goes to ``progress(message,
    position, length)`` when given, else to the ``pdd`` logger (INFO, at most once a second).

Data
    ``pdd.Dataset(path)``: a converted dataset's tables as ``pyarrow.Table`` (Arrow's C stream
    interface: the Rust buffers, no copy through Python objects).

Policies
    ``pdd.Policy.load(policy_dir, variant="dmw", embeddings=EMB_DIR)``: a trained variant that
    decides from an observation dict (see ``Policy``) as ``pdd sim`` does; ``pdd.Observer(route)``
    makes those observations from world-frame state by the simulator's rules.
"""

import json
import logging
import os
import time

from . import _pdd
from ._pdd import PddError

__version__ = _pdd.__version__
__all__ = [
    "PddError",
    "Dataset",
    "Policy",
    "Observer",
    "synth",
    "convert",
    "validate",
    "stats",
    "split",
    "cluster",
    "align_score",
    "export",
    "pipeline_run",
]

log = logging.getLogger("pdd")


def _value(v):
    """A keyword argument as the native layer takes it: a bool, or its value(s) as strings."""
    if isinstance(v, bool):
        return v
    if isinstance(v, (list, tuple)):
        return [os.fspath(x) if isinstance(x, os.PathLike) else str(x) for x in v]
    return [os.fspath(v) if isinstance(v, os.PathLike) else str(v)]


def _logger(stage):
    last = [0.0]

    def report(message, position, length):
        now = time.monotonic()
        if now - last[0] >= 1.0 or (length and position >= length):
            last[0] = now
            if length:
                log.info("%s: %d/%d", message or stage, position, length)
            else:
                log.info("%s: %d", message or stage, position)

    return report


def _stage(stage, args, kwargs):
    progress = kwargs.pop("progress", None)
    named = [(k, _value(v)) for k, v in kwargs.items() if v is not None]
    positional = [os.fspath(a) if isinstance(a, os.PathLike) else str(a) for a in args]
    return json.loads(_pdd.run_stage(stage, positional, named, progress or _logger(stage)))


def synth(**kwargs):
    """``pdd synth``: a synthetic PDD in the raw format (``out=``, ``drivers=``, ``seed=``...)."""
    return _stage("synth", (), kwargs)


def convert(*args, **kwargs):
    """``pdd convert RAW``: a raw PDD into the Parquet dataset (``out=``...)."""
    return _stage("convert", args, kwargs)


def validate(*args, **kwargs):
    """``pdd validate DIR``: checks a raw PDD, a dataset, or an artifact for leakage."""
    return _stage("validate", args, kwargs)


def stats(*args, **kwargs):
    """``pdd stats DATASET``: route statistics and driving metrics (``out=``...)."""
    return _stage("stats", args, kwargs)


def split(*args, **kwargs):
    """``pdd split DATASET``: ID/OOD drivers and train/test routes (``out=``, ``ood=``...)."""
    return _stage("split", args, kwargs)


def cluster(*args, **kwargs):
    """``pdd cluster DATASET``: drivers clustered by behaviour (``splits=``, ``out=``...)."""
    return _stage("cluster", args, kwargs)


def align_score(*args, **kwargs):
    """``pdd align-score``: the Alignment Score of roll-outs against the clusters."""
    return _stage("align_score", args, kwargs)


def export(*args, **kwargs):
    """``pdd export DATASET``: training shards (``splits=``, ``out=``, ``format=``...)."""
    return _stage("export", args, kwargs)


def pipeline_run(*args, **kwargs):
    """``pdd pipeline run``: every stage from one config (``config=``, ``from_``/``only=``)."""
    if "from_" in kwargs:
        kwargs["from"] = kwargs.pop("from_")
    return _stage("pipeline_run", args, kwargs)


def _table(stream):
    import pyarrow as pa

    return pa.RecordBatchReader._import_from_c(stream.address()).read_all()


class Dataset:
    """A converted dataset (the output of ``pdd convert``)."""

    def __init__(self, path):
        self._ds = _pdd.Dataset(os.fspath(path))
        self.root = self._ds.root
        self.manifest = json.loads(self._ds.manifest_json())

    def frames(self, driver=None, route=None):
        """The frames of every route, of one driver's or of one route's, in (driver, route,
        frame) order, with the types the Parquet files store and ``driver_id``, ``route_id``
        last (strings)."""
        return _table(self._ds.table("frames", driver, route))

    def actors(self, driver=None, route=None):
        """The surrounding vehicles, walkers and static objects, as ``frames``."""
        return _table(self._ds.table("actors", driver, route))

    def signals(self, driver=None, route=None):
        """Traffic lights and stop signs, as ``frames``."""
        return _table(self._ds.table("signals", driver, route))

    def images(self, driver=None, route=None):
        """The camera frames' index (paths, thumbnails), as ``frames``."""
        return _table(self._ds.table("images", driver, route))

    def routes(self):
        """``routes.parquet``: one row per (driver, route)."""
        return _table(self._ds.file("routes.parquet"))

    def drivers(self):
        """``drivers.parquet``: one row per driver, with the questionnaire's answers."""
        return _table(self._ds.file("drivers.parquet"))

    def driver_ids(self):
        """The drivers' ids, sorted."""
        return self._ds.driver_ids()

    def profile_text(self, driver):
        """The driver's profile text P^m (None where the dataset has none)."""
        return self._ds.profile_text(driver)

    def __repr__(self):
        c = self.manifest.get("counts", {})
        return f"pdd.Dataset({str(self.root)!r}: {c.get('drivers')} drivers, {c.get('routes')} routes, {c.get('frames')} frames)"


def _json(obs):
    """JSON of an observation, NaN as null (unknown)."""
    try:
        return json.dumps(obs, allow_nan=False)
    except ValueError:
        clean = lambda v: None if isinstance(v, float) and v != v else ({k: clean(x) for k, x in v.items()} if isinstance(v, dict) else ([clean(x) for x in v] if isinstance(v, (list, tuple)) else v))
        return json.dumps(clean(obs), allow_nan=False)


def _thumbnail(t):
    if t is None:
        return None
    if isinstance(t, (bytes, bytearray, memoryview)):
        return bytes(t)
    import numpy as np

    a = np.ascontiguousarray(t, dtype=np.uint8)
    if a.ndim != 3 or a.shape[2] != 3:
        raise PddError(f"invalid parameter `thumbnail`: an HxWx3 uint8 RGB array, got shape {a.shape}")
    return a.tobytes()


class Policy:
    """A variant trained by ``pdd policy train``.

    An observation is a dict (unknown values None), positions in the ego's frame with x
    forward and y to the right:

    - ``speed_mps``; ``accel_lon_mps2``, ``accel_lat_mps2`` (speed times yaw rate),
      ``yaw_rate_dps``: the changes over the last decision interval (0.2 s in the PDD), as
      ``pdd sim`` computes them; ``yaw_rad``: the ego's heading in the frame of the actors'
      velocities (0 when they are in the ego's frame);
    - ``speed_limit_kmh``, ``expert_target_mps`` (None without PDM-Lite), ``is_junction`` (1/0);
    - ``target_point``, ``target_point_next``: the route's next two target points [x, y];
    - ``hold_point``, ``hold_point_next`` (optional): the same two points of the route's path
      moved to the ego's own offset across it, where holding its lane takes it (the safety
      layer steers there while the lane the policy moves into has no gap); absent or None,
      the route target points stand in for them (``pdd.Observer`` computes them);
    - ``front_vehicle``: ``{"distance_m", "speed_mps"}`` of the nearest vehicle ahead in the
      ego's lane, or None;
    - ``actors``: ``[{"kind": "vehicle"|"walker"|"static", "x_m", "y_m", "vx_mps", "vy_mps",
      "length_m", "width_m"}]`` (``width_m`` optional: absent or None, two fifths of the
      length stand in);
    - ``light``: ``{"distance_m", "state": "red"|"yellow"|"green"}`` of the light governing the
      ego while its stop line is ahead, or None;
    - ``stop_sign_m``: the distance to the stop line of the next stop sign not yet stopped for
      (stopped for: at most 0.3 m/s within 12 m of its line), or None;
    - ``lane_end_m`` (optional): from the ego's centre along the route to the end of the lane
      it drives in, where that lane ends and the route goes on in another (a merge, an exit;
      negative past it), or None; the safety layer stops before it until the lane moved
      into leaves a gap (the network does not read it).

    ``pdd sim --trace FILE`` writes the observations it decided from in this shape.
    """

    def __init__(self, native):
        self._p = native

    @classmethod
    def load(cls, policy_dir, variant="dmw", embeddings=None):
        """Variant ``variant`` of ``policy_dir``; ``embeddings`` is EMB_DIR of ``pdd encoders
        embed`` (the dmw and vanilla variants read the driver's z_p)."""
        return cls(_pdd.Policy.load(os.fspath(policy_dir), variant, None if embeddings is None else os.fspath(embeddings)))

    @property
    def variant(self):
        return self._p.variant

    @property
    def image_size(self):
        """(width, height) of the thumbnail the variant reads, or None."""
        return self._p.image_size

    def thumbnail(self, rgb):
        """An HxWx3 uint8 RGB camera frame resized to ``image_size`` as ``pdd convert``
        makes thumbnails (area average), as the HxWx3 array ``decide`` reads."""
        import numpy as np

        a = np.ascontiguousarray(rgb, dtype=np.uint8)
        if a.ndim != 3 or a.shape[2] != 3:
            raise PddError(f"invalid parameter `thumbnail`: an HxWx3 uint8 RGB array, got shape {a.shape}")
        w, h = self.image_size or (0, 0)
        return np.frombuffer(self._p.thumbnail(a.tobytes(), a.shape[1], a.shape[0]), dtype=np.uint8).reshape(h, w, 3)

    def decide(self, obs, driver, instruction=None, style=None):
        """(throttle, brake, steer, cell): the controls and the residual cell chosen for
        observation ``obs`` of ``driver`` under ``instruction`` (its text; ``style`` the label
        the StyleDrive-like variant reads, by default the instruction classifier's). A variant
        that reads images takes ``obs["thumbnail"]``, an HxWx3 uint8 RGB array."""
        obs = dict(obs)
        thumb = _thumbnail(obs.pop("thumbnail", None))
        return self._p.decide(_json(obs), driver, instruction, style, thumb)

    def decide_batch(self, observations, drivers, instructions=None, styles=None):
        """``decide`` for many observations in one network call; ``drivers`` (and
        ``instructions``, ``styles``) one per observation, or one for all."""
        obs = [dict(o) for o in observations]
        n = len(obs)
        each = lambda v: list(v) if isinstance(v, (list, tuple)) else [v] * n
        thumbs = [_thumbnail(o.pop("thumbnail", None)) for o in obs]
        if any(t is not None for t in thumbs):
            if any(t is None for t in thumbs):
                raise PddError("invalid parameter `thumbnail`: give every observation a thumbnail, or none")
            joined = b"".join(thumbs)
        else:
            joined = None
        return self._p.decide_batch(_json(obs), each(drivers), each(instructions), each(styles), joined)


class Observer:
    """One route's observations from world-frame state, by ``pdd sim``'s rules.

    ``route``: the route's points [x, y] in the world frame, in driving order (a CARLA global
    plan's locations). Each ``observe(frame)`` takes one frame, a dict in the world frame
    (CARLA's axes; m, rad, m/s):

    - ``ego``: ``{"x_m", "y_m", "yaw_rad", "speed_mps"}``; ``dt_s``: the time since the last
      frame (the accelerations and yaw rate are differences over it);
    - ``actors``: ``[{"id", "kind": "vehicle"|"walker"|"static", "x_m", "y_m", "yaw_rad",
      "speed_mps", "length_m", "width_m"}]`` (their boxes);
    - ``lights``: ``[{"id", "x_m", "y_m", "state"}]`` at their stop lines; ``stop_signs``:
      ``[{"id", "x_m", "y_m"}]`` at theirs (those off the route are left out);
    - ``speed_limit_kmh``, ``expert_target_mps``, ``is_junction``: None where unknown;
      ``lane_end_m``: where the map says the ego's lane ends and the route goes on in another
      lane, the distance to that end along the route (CARLA: the last waypoint of the lane),
      else None;

    and returns the observation ``Policy.decide`` reads: the arc length along the route, the
    route target points, the front vehicle in the ego's lane, the surroundings and the
    stop-sign account are the simulator's. ``pdd sim --trace`` writes both for every frame.
    """

    def __init__(self, route):
        self._o = _pdd.Observer([[float(p[0]), float(p[1])] for p in route])

    @property
    def length_m(self):
        return self._o.length_m

    @property
    def progress_m(self):
        """How far along the route the ego was at the last frame (m), None before the first."""
        return self._o.progress_m

    def observe(self, frame):
        return json.loads(self._o.observe(_json(frame)))
