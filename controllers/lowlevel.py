"""Low-level controller: potential-field force → (v, ω) on the terrain tangent plane → wheels.

The thesis moves robots kinematically along the force direction (§5.3 "movement" phase); here
a differential-drive robot has to turn towards it. Speed is proportional to the force magnitude
up to ``max_speed`` (reached at ``full_speed_force``), reduced while the heading error is large;
the turn rate is proportional to the heading error up to ``max_turn_rate``. Downhill, gravity
can push the robot past the speed its wheels are commanded (the wheel servo yields under load):
while the ground falls ahead, :func:`hold_speed` lowers both wheel commands by
``speed_hold_gain`` × the measured excess over ``max_speed``, so the robot brakes instead of
running away (on slopes steeper than its motors can
hold, the motors brake at their torque limit and the robot still slides: physics).
"""

from __future__ import annotations

import math

import numpy as np

from controllers.fields import vector_length
from mjswarm.types import DiffDriveParams, Perception, WheelCommand


def wheels_from_twist(v: float, omega: float, p: DiffDriveParams) -> WheelCommand:
    """Forward speed ``v`` (m/s) and turn rate ``omega`` (rad/s, CCW about the up normal) to
    wheel speeds (rad/s), scaled down together if a wheel would exceed its limit."""
    half = 0.5 * p.track_width
    left = (v - omega * half) / p.wheel_radius
    right = (v + omega * half) / p.wheel_radius
    peak = max(abs(left), abs(right))
    limit = p.max_wheel_speed
    if peak > limit:
        s = limit / peak
        left, right = left * s, right * s
    return WheelCommand(float(left), float(right))


def hold_speed(left, right, forward_speed, descent, p: DiffDriveParams):
    """Downhill speed hold: wheel speeds ``left``, ``right`` (rad/s) lowered together by
    ``speed_hold_gain`` × (|``forward_speed``| − ``max_speed``) (m/s, measured along the heading),
    against the direction of travel, while the robot is faster than ``max_speed`` going
    downhill: ``descent`` (n_x·h_x + n_y·h_y of the terrain normal n and the heading h, > 0 when
    the ground falls ahead) has the sign of the travel. Unchanged otherwise (on level ground
    always). Scalars or arrays (R,); returns (left, right) rad/s."""
    forward = np.asarray(forward_speed, dtype=float)
    excess = np.abs(forward) - p.max_speed
    over = (excess > 0.0) & (np.sign(forward) * np.asarray(descent, dtype=float) > 0.0)
    if not np.any(over):
        return left, right
    cut = np.where(over, np.sign(forward) * p.speed_hold_gain * excess / p.wheel_radius, 0.0)
    limit = p.max_wheel_speed
    return np.clip(left - cut, -limit, limit), np.clip(right - cut, -limit, limit)


def signed_angle(a: tuple[float, ...], b: tuple[float, ...], n: tuple[float, ...]) -> float:
    """Signed angle (rad) from ``a`` to ``b`` about ``n`` (positive CCW); 3-tuples of floats."""
    (ax, ay, az), (bx, by, bz), (nx, ny, nz) = a, b, n
    cx, cy, cz = ay * bz - az * by, az * bx - ax * bz, ax * by - ay * bx
    sin = cx * nx + cy * ny + cz * nz
    return math.atan2(sin, ax * bx + ay * by + az * bz)


def _clip(x: float, lo: float, hi: float) -> float:
    """``float(np.clip(x, lo, hi))`` for floats, bit for bit: a NaN gives NaN, and a tie with
    a bound of the other sign of zero (max_turn_rate = 0) keeps numpy's choice."""
    if x != x or lo != lo or hi != hi:
        return x if lo == lo and hi == hi else math.nan
    x = lo if lo > x else x
    return hi if hi < x else x


def _tangent(
    v: np.ndarray, n: np.ndarray, nx: float, ny: float, nz: float
) -> tuple[float, float, float]:
    """Components of ``v - np.dot(v, n) * n``: the (3,) vector ``v`` projected on the plane of
    the unit normal ``n`` (3,), whose components are ``nx, ny, nz``. The same dot product and
    the same elementwise float operations as the numpy expression, bit for bit, without the
    per-operation overhead of numpy on a 3-vector."""
    a = float(v.dot(n))
    vx, vy, vz = v.tolist()
    return vx - a * nx, vy - a * ny, vz - a * nz


def twist_towards(
    direction: np.ndarray, speed: float, perception: Perception, p: DiffDriveParams
) -> tuple[float, float]:
    """(v, ω) that turns the robot towards ``direction`` (3,) and drives at ``speed`` m/s.

    The direction is projected onto the terrain tangent plane; forward speed falls with the
    cosine of the heading error and is zero while facing more than 90° away.
    """
    if speed <= 0.0:
        return 0.0, 0.0
    n = perception.terrain_normal
    nx, ny, nz = n.tolist()
    dx, dy, dz = _tangent(direction, n, nx, ny, nz)
    norm = vector_length(np.array((dx, dy, dz)))
    if norm < 1e-9:
        return 0.0, 0.0
    s = float(perception.heading.dot(n))
    hx, hy, hz = perception.heading.tolist()
    hx, hy, hz = hx - s * nx, hy - s * ny, hz - s * nz  # heading on the tangent plane
    err = signed_angle((hx, hy, hz), (dx / norm, dy / norm, dz / norm), (nx, ny, nz))
    omega = _clip(p.heading_gain * err, -p.max_turn_rate, p.max_turn_rate)
    v = min(speed, p.max_speed) * max(math.cos(err), 0.0)
    return v, omega


def command_from_force(
    force: np.ndarray, perception: Perception, p: DiffDriveParams
) -> WheelCommand:
    """Wheel command for a potential-field force (3,): speed ∝ |tangential force| up to the max."""
    n = perception.terrain_normal
    ft = np.array(_tangent(force, n, *n.tolist()))
    mag = vector_length(ft)
    speed = p.max_speed * min(mag / p.full_speed_force, 1.0)
    v, omega = twist_towards(ft, speed, perception, p)
    w = wheels_from_twist(v, omega, p)
    h = perception.heading
    descent = float(n[0] * h[0] + n[1] * h[1])
    left, right = hold_speed(w.left, w.right, float(perception.velocity.dot(h)), descent, p)
    return w if left is w.left else WheelCommand(float(left), float(right))


def commands_from_forces(
    forces: np.ndarray,
    normals: np.ndarray,
    headings: np.ndarray,
    p: DiffDriveParams,
    velocities: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`command_from_force` for many robots at once: forces (R, 3), terrain normals
    (R, 3), headings (R, 3) and measured velocities (R, 3) m/s (None: no speed hold). Returns
    the left and right wheel speeds (R,) rad/s each.

    The same steps in numpy over all robots; the dot products add in a different order, so
    the wheel speeds agree with the robot-by-robot ones to rounding.
    """
    ft = forces - np.add.reduce(forces * normals, axis=1)[:, None] * normals
    mag = np.sqrt(np.add.reduce(ft * ft, axis=1))
    speed = p.max_speed * np.minimum(mag / p.full_speed_force, 1.0)
    # twist_towards(ft, speed): the direction projected once more, as the scalar path does
    d = ft - np.add.reduce(ft * normals, axis=1)[:, None] * normals
    norm = np.sqrt(np.add.reduce(d * d, axis=1))
    moving = (speed > 0.0) & (norm >= 1e-9)
    d = d / np.where(moving, norm, 1.0)[:, None]
    h = headings - np.add.reduce(headings * normals, axis=1)[:, None] * normals
    sin = np.add.reduce(np.cross(h, d) * normals, axis=1)
    err = np.arctan2(sin, np.add.reduce(h * d, axis=1))
    omega = np.where(moving, np.clip(p.heading_gain * err, -p.max_turn_rate, p.max_turn_rate), 0.0)
    v = np.where(moving, np.minimum(speed, p.max_speed) * np.maximum(np.cos(err), 0.0), 0.0)
    # wheels_from_twist
    half = 0.5 * p.track_width
    left = (v - omega * half) / p.wheel_radius
    right = (v + omega * half) / p.wheel_radius
    peak = np.maximum(np.abs(left), np.abs(right))
    limit = p.max_wheel_speed
    s = np.where(peak > limit, limit / np.where(peak > 0.0, peak, 1.0), 1.0)
    if velocities is None:
        return left * s, right * s
    forward = np.add.reduce(np.asarray(velocities, dtype=float) * headings, axis=1)
    descent = normals[:, 0] * headings[:, 0] + normals[:, 1] * headings[:, 1]
    return hold_speed(left * s, right * s, forward, descent, p)
