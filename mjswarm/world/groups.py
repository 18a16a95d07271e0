"""Geom groups and collision bits shared by every world builder and sensor.

Sensors mask rays by geom group (rays that may hit the hfield cost ~30x more, docs/thesis-notes.md), and
contacts are filtered by contype/conaffinity: wheels touch only the ground; chassis touch
obstacles, walls, other chassis and the ground (a robot on its side or upside down rests on its
body, whose wheels then turn in the air); the roll bar (the mast) touches only the ground. MuJoCo collides two geoms when
``(contype1 & conaffinity2) or (contype2 & conaffinity1)``.
"""

GROUP_TERRAIN = 0
GROUP_OBSTACLE = 1  # obstacles and boundary walls
GROUP_ROBOT = 2  # chassis and roll bar
GROUP_MARKER = 3  # task-source markers (never collide)
GROUP_WHEEL = 4  # wheels and caster

BIT_GROUND = 1
BIT_OBSTACLE = 2
BIT_CHASSIS = 4

# (contype, conaffinity) per kind of geom
COLLIDE_TERRAIN = (BIT_GROUND, 0)
COLLIDE_OBSTACLE = (BIT_OBSTACLE, 0)
COLLIDE_WHEEL = (0, BIT_GROUND)
COLLIDE_CHASSIS = (BIT_CHASSIS, BIT_OBSTACLE | BIT_CHASSIS | BIT_GROUND)
COLLIDE_ROLL_BAR = (0, BIT_GROUND)
COLLIDE_NONE = (0, 0)


def group_mask(*groups: int) -> list[int]:
    """A 6-entry ``geomgroup`` mask for ``mj_ray`` that enables only ``groups``."""
    return [1 if g in groups else 0 for g in range(6)]
