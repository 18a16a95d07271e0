"""The low-level controller's plain-float projection gives the numpy formula's wheel commands
bit for bit."""

from __future__ import annotations

import math

import numpy as np

from controllers.lowlevel import DiffDriveParams, command_from_force, twist_towards
from mjswarm.types import Perception

# --- low-level controller: the numpy formula of the projection, as before -------------------


def _numpy_twist(direction, speed, perception, p):  # noqa: ANN001, ANN202
    from controllers.fields import vector_length
    from controllers.lowlevel import _clip, signed_angle

    n = perception.terrain_normal
    d = direction - np.dot(direction, n) * n
    norm = vector_length(d)
    if norm < 1e-9 or speed <= 0.0:
        return 0.0, 0.0
    s = float(np.dot(perception.heading, n))
    h = (perception.heading - s * n).tolist()
    err = signed_angle(tuple(h), tuple((d / norm).tolist()), tuple(n.tolist()))
    omega = _clip(p.heading_gain * err, -p.max_turn_rate, p.max_turn_rate)
    return min(speed, p.max_speed) * max(math.cos(err), 0.0), omega


def _numpy_command(force, perception, p):  # noqa: ANN001, ANN202
    from controllers.fields import vector_length
    from controllers.lowlevel import wheels_from_twist

    n = perception.terrain_normal
    ft = force - np.dot(force, n) * n
    speed = p.max_speed * min(vector_length(ft) / p.full_speed_force, 1.0)
    return wheels_from_twist(*_numpy_twist(ft, speed, perception, p), p)


def _bits(values: tuple[float, ...]) -> tuple[str, ...]:
    return tuple(float(v).hex() for v in values)


def test_command_from_force_matches_the_numpy_formula_bit_for_bit() -> None:
    rng = np.random.default_rng(8)
    drives = (DiffDriveParams(), DiffDriveParams(max_turn_rate=0.0), DiffDriveParams(max_speed=50))
    z = np.zeros(3)
    for k in range(3000):
        n = np.array([-0.0, -0.0, 1.0]) if k % 3 == 0 else rng.normal(size=3) + [0, 0, 3]
        n = n / np.linalg.norm(n)
        h = rng.normal(size=3)
        h -= h.dot(n) * n
        h /= np.linalg.norm(h)
        force = rng.normal(size=3) * 10.0 ** rng.integers(-10, 4)
        if k % 10 == 0:
            force[:2] = 0.0
        per = Perception(k, 0.0, z, 0.0, h, z, n, 0, False)
        drive = drives[k % 3]
        got, want = command_from_force(force, per, drive), _numpy_command(force, per, drive)
        assert _bits((got.left, got.right)) == _bits((want.left, want.right)), k
        for speed in (0.0, 1.0, 9.0):
            got = twist_towards(force, speed, per, drive)
            assert _bits(got) == _bits(_numpy_twist(force, speed, per, drive)), k
