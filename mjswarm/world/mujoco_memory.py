"""How much arena memory (MJCF ``<size memory>``) a MuJoCo model of ours needs.

MuJoCo keeps contacts, constraint rows and its scratch stack in one arena per ``MjData``. Left
to MuJoCo, the arena grows with the square of the degrees of freedom: 200 MB at 200 robots,
3 GB at 1,000, and at 5,000 robots it could not be allocated. What a world really needs:

- a robot uses ~15 kB (the most a 200-robot bench run used: 4 contacts and 10 constraint rows
  per robot); MEMORY_PER_ROBOT_KB leaves room for crowds;
- every collision pass (``mj_collision``, in ``mj_step`` and ``mj_forward``) reserves a
  broad-phase buffer of BROADPHASE_BYTES_PER_BODY_PAIR per pair of bodies (measured on
  MuJoCo 4.0.1), contacts or not. It is reserved, not written, so it costs address space, not
  resident memory.
"""

from __future__ import annotations

import math

MEMORY_BASE_KB = 16 * 1024  # a world's own scratch space (MuJoCo's default for 5 robots: 15 MB)
STATIC_MEMORY_KB = 256  # a model of static geoms only (no contacts): the obstacle ray model
MEMORY_PER_ROBOT_KB = 64
BROADPHASE_BYTES_PER_BODY_PAIR = 8


def broadphase_kb(bodies: int) -> int:
    """kB the broad phase reserves in a model of ``bodies`` bodies (the world body included)."""
    pairs = bodies * (bodies - 1) // 2
    return math.ceil(BROADPHASE_BYTES_PER_BODY_PAIR * pairs / 1024)


def arena_memory(robots: int, bodies: int, base_kb: int = MEMORY_BASE_KB) -> str:
    """MJCF ``<size memory>`` of a model with ``robots`` robots and ``bodies`` bodies (the world
    body included): ``base_kb``, MEMORY_PER_ROBOT_KB per robot and the broad phase's buffer."""
    return f"{base_kb + MEMORY_PER_ROBOT_KB * robots + broadphase_kb(bodies)}K"
