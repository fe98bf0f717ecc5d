"""Stand-in for leaderboard.autoagents.autonomous_agent (Leaderboard 2.0): the base class the
agent subclasses, as far as the agent uses it."""
from enum import Enum


class Track(Enum):
    SENSORS = "SENSORS"
    MAP = "MAP"


class AutonomousAgent:
    def __init__(self, carla_host, carla_port, debug=False):
        self.track = Track.SENSORS
        self._global_plan = None
        self._global_plan_world_coord = None

    def set_global_plan(self, global_plan_gps, global_plan_world_coord):
        # The real one downsamples the plan here; the agent keeps the dense one itself.
        self._global_plan = global_plan_gps
        self._global_plan_world_coord = global_plan_world_coord[::50]
