"""A stand-in for the few classes of CARLA's Python API that examples/carla_agent/pdd_agent.py
touches, serving a world the test sets frame by frame (no CARLA server)."""
import fnmatch
import math


class Vector3D:
    def __init__(self, x=0.0, y=0.0, z=0.0):
        self.x, self.y, self.z = float(x), float(y), float(z)


class Location(Vector3D):
    pass


class Rotation:
    def __init__(self, pitch=0.0, yaw=0.0, roll=0.0):
        self.pitch, self.yaw, self.roll = float(pitch), float(yaw), float(roll)


class Transform:
    def __init__(self, location=None, rotation=None):
        self.location = location or Location()
        self.rotation = rotation or Rotation()

    def transform(self, loc):
        """A point of this transform's frame in the world (CARLA: x forward, y right)."""
        c, s = math.cos(math.radians(self.rotation.yaw)), math.sin(math.radians(self.rotation.yaw))
        return Location(self.location.x + c * loc.x - s * loc.y, self.location.y + s * loc.x + c * loc.y, self.location.z + loc.z)


class BoundingBox:
    def __init__(self, location=None, extent=None):
        self.location = location or Location()
        self.extent = extent or Vector3D()


class VehicleControl:
    def __init__(self, throttle=0.0, steer=0.0, brake=0.0, hand_brake=False, reverse=False):
        self.throttle, self.steer, self.brake, self.hand_brake, self.reverse = throttle, steer, brake, hand_brake, reverse


class _State:
    def __init__(self, name):
        self.name = name

    def __str__(self):
        return self.name


class TrafficLightState:
    Red, Yellow, Green, Off, Unknown = (_State(n) for n in ("Red", "Yellow", "Green", "Off", "Unknown"))


class Waypoint:
    def __init__(self, location, is_junction=False):
        self.transform = Transform(location)
        self.is_junction = is_junction
        self.lane_id, self.lane_type, self.lane_width = -1, "Driving", 3.5


class Actor:
    def __init__(self, id, type_id, transform, velocity=None, extent=None):
        self.id, self.type_id = id, type_id
        self._transform = transform
        self._velocity = velocity or Vector3D()
        self.bounding_box = BoundingBox(extent=extent or Vector3D(1.0, 1.0, 1.0))
        self.trigger_volume = BoundingBox()

    def get_transform(self):
        return self._transform

    def get_location(self):
        return self._transform.location

    def get_velocity(self):
        return self._velocity


class Vehicle(Actor):
    def __init__(self, *a, speed_limit=0.0, **k):
        super().__init__(*a, **k)
        self._limit = speed_limit

    def get_speed_limit(self):
        return self._limit


class TrafficLight(Actor):
    def __init__(self, id, state, stop_points):
        super().__init__(id, "traffic.traffic_light", Transform(stop_points[0]))
        self._state, self._stops = state, stop_points

    def get_state(self):
        return self._state

    def get_stop_waypoints(self):
        return [Waypoint(p) for p in self._stops]


class ActorList(list):
    def filter(self, pattern):
        return ActorList(a for a in self if fnmatch.fnmatch(a.type_id, pattern))


class WorldSettings:
    def __init__(self, fixed_delta_seconds):
        self.fixed_delta_seconds = fixed_delta_seconds


class Map:
    def __init__(self, name, is_junction):
        self.name, self._junction = name, is_junction

    def get_waypoint(self, location):
        return Waypoint(Location(location.x, location.y, location.z), self._junction)


class World:
    def __init__(self, actors, delta):
        self._actors, self._delta = ActorList(actors), delta

    def get_actors(self):
        return self._actors

    def get_settings(self):
        return WorldSettings(self._delta)
