"""Stand-in for srunner's CarlaDataProvider: the world, map and hero the test sets."""


class CarlaDataProvider:
    world = None
    map = None
    hero = None

    @classmethod
    def get_world(cls):
        return cls.world

    @classmethod
    def get_map(cls):
        return cls.map

    @classmethod
    def get_hero_actor(cls):
        return cls.hero
