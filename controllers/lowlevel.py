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

Every stage is written once, for R robots at once (arrays with one row per robot); one robot
is R = 1 (:func:`command_from_force`, :func:`twist_towards` and :func:`wheels_from_twist`
call the same functions with one row).
"""

from __future__ import annotations

import numpy as np

from mjswarm.perceptions import Perceptions
from mjswarm.types import DiffDriveParams, Perception, WheelCommand


def wheels_from_twists(
    v: np.ndarray, omega: np.ndarray, p: DiffDriveParams
) -> tuple[np.ndarray, np.ndarray]:
    """Forward speeds ``v`` (R,) m/s and turn rates ``omega`` (R,) rad/s (CCW about the up
    normal) to left and right wheel speeds (R,) rad/s each, a robot's two scaled down together
    if one would exceed the wheel limit."""
    half = 0.5 * p.track_width
    left = (v - omega * half) / p.wheel_radius
    right = (v + omega * half) / p.wheel_radius
    peak = np.maximum(np.abs(left), np.abs(right))
    limit = p.max_wheel_speed
    s = np.where(peak > limit, limit / np.where(peak > 0.0, peak, 1.0), 1.0)
    return left * s, right * s


_YZX, _ZXY = np.array([1, 2, 0]), np.array([2, 0, 1])  # the components' order in a × b


def _clip(x: np.ndarray, lo: float, hi: float) -> np.ndarray:
    """``np.clip(x, lo, hi)`` bit for bit (signed zeros and NaN included) without its
    wrapper's overhead; the two ufuncs agree with it whenever ``lo < hi``."""
    return np.minimum(hi, np.maximum(lo, x)) if lo < hi else np.clip(x, lo, hi)


def _on_plane(v: np.ndarray, normals: np.ndarray) -> np.ndarray:
    """Rows of ``v`` (R, 3) projected on the planes of the unit ``normals`` (R, 3)."""
    return v - np.add.reduce(v * normals, axis=1)[:, None] * normals


def twists_towards(
    directions: np.ndarray,
    speeds: np.ndarray,
    normals: np.ndarray,
    headings: np.ndarray,
    p: DiffDriveParams,
) -> tuple[np.ndarray, np.ndarray]:
    """(v, ω) (R,) m/s and rad/s that turn each robot towards its ``directions`` row (R, 3) and
    drive at ``speeds`` (R,) m/s, on terrain with unit ``normals`` (R, 3), facing ``headings``
    (R, 3).

    The direction is projected onto the terrain tangent plane; forward speed falls with the
    cosine of the heading error and is zero while facing more than 90° away; the turn rate is
    ``heading_gain`` × the error, clipped to ``max_turn_rate``. A robot with no speed, or
    whose direction has no part along the plane, stands still.
    """
    return _twists_on_plane(_on_plane(directions, normals), speeds, normals, headings, p)


def _twists_on_plane(
    d: np.ndarray, speeds: np.ndarray, normals: np.ndarray, headings: np.ndarray, p: DiffDriveParams
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`twists_towards` for directions ``d`` (R, 3) already on the tangent planes."""
    norm = np.sqrt(np.add.reduce(d * d, axis=1))
    moving = (speeds > 0.0) & (norm >= 1e-9)
    d = d / np.where(moving, norm, 1.0)[:, None]
    h = _on_plane(headings, normals)  # heading on the tangent plane
    cross = h.take(_YZX, axis=1) * d.take(_ZXY, axis=1) - h.take(_ZXY, axis=1) * d.take(
        _YZX, axis=1
    )
    sin = np.add.reduce(cross * normals, axis=1)  # n · (h × d)
    err = np.arctan2(sin, np.add.reduce(h * d, axis=1))  # signed, CCW about the normal
    omega = np.where(moving, _clip(p.heading_gain * err, -p.max_turn_rate, p.max_turn_rate), 0.0)
    v = np.where(moving, np.minimum(speeds, p.max_speed) * np.maximum(np.cos(err), 0.0), 0.0)
    return v, omega


def commands_from_forces(
    forces: np.ndarray,
    normals: np.ndarray,
    headings: np.ndarray,
    p: DiffDriveParams,
    velocities: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds for potential-field forces (R, 3) (unitless): terrain normals (R, 3),
    headings (R, 3) and measured velocities (R, 3) m/s (None: no speed hold). Speed ∝
    |force along the terrain plane| up to ``max_speed`` (at ``full_speed_force``). Returns the
    left and right wheel speeds (R,) rad/s each."""
    ft = _on_plane(forces, normals)
    mag = np.sqrt(np.add.reduce(ft * ft, axis=1))
    speed = p.max_speed * np.minimum(mag / p.full_speed_force, 1.0)
    left, right = wheels_from_twists(*_twists_on_plane(ft, speed, normals, headings, p), p)
    if velocities is None:
        return left, right
    forward = np.add.reduce(np.asarray(velocities, dtype=float) * headings, axis=1)
    descent = normals[:, 0] * headings[:, 0] + normals[:, 1] * headings[:, 1]
    return hold_speed(left, right, forward, descent, p)


def wheel_commands(
    forces: np.ndarray, perceptions: Perceptions, at: np.ndarray, p: DiffDriveParams
) -> np.ndarray:
    """:func:`commands_from_forces` for robots ``at`` (k,) of ``perceptions`` (their terrain
    normals, headings and velocities) with forces (k, 3): wheel speeds (k, 2) rad/s (left,
    right)."""
    left, right = commands_from_forces(
        np.asarray(forces, dtype=float).reshape(-1, 3),
        perceptions.terrain_normal[at],
        perceptions.heading[at],
        p,
        perceptions.velocity[at],
    )
    return np.column_stack((left, right))


def command_from_force(
    force: np.ndarray, perception: Perception, p: DiffDriveParams
) -> WheelCommand:
    """One robot's wheel command for a potential-field force (3,) (:func:`wheel_commands`)."""
    return WheelCommand(*wheel_commands(force, Perceptions.of([perception]), _ONE, p)[0].tolist())


_ONE = np.zeros(1, dtype=np.intp)  # the robot of a batch of one


def twist_towards(
    direction: np.ndarray, speed: float, perception: Perception, p: DiffDriveParams
) -> tuple[float, float]:
    """One robot's (v, ω) (m/s, rad/s) towards ``direction`` (3,) at ``speed`` m/s
    (:func:`twists_towards`)."""
    v, omega = twists_towards(
        np.asarray(direction, dtype=float).reshape(1, 3),
        np.array([speed], dtype=float),
        perception.terrain_normal.reshape(1, 3),
        perception.heading.reshape(1, 3),
        p,
    )
    return float(v[0]), float(omega[0])


def wheels_from_twist(v: float, omega: float, p: DiffDriveParams) -> WheelCommand:
    """One robot's wheel speeds (rad/s) for ``v`` m/s and ``omega`` rad/s
    (:func:`wheels_from_twists`)."""
    left, right = wheels_from_twists(np.array([v], dtype=float), np.array([omega], dtype=float), p)
    return WheelCommand(float(left[0]), float(right[0]))


def hold_speed(
    left: np.ndarray,
    right: np.ndarray,
    forward_speed: np.ndarray,
    descent: np.ndarray,
    p: DiffDriveParams,
) -> tuple[np.ndarray, np.ndarray]:
    """Downhill speed hold: wheel speeds ``left``, ``right`` (rad/s) lowered together by
    ``speed_hold_gain`` × (|``forward_speed``| − ``max_speed``) (m/s, measured along the heading),
    against the direction of travel, while the robot is faster than ``max_speed`` going
    downhill: ``descent`` (n_x·h_x + n_y·h_y of the terrain normal n and the heading h, > 0 when
    the ground falls ahead) has the sign of the travel. Unchanged otherwise (on level ground
    always). Arrays (R,) (or scalars); returns (left, right) rad/s."""
    forward = np.asarray(forward_speed, dtype=float)
    excess = np.abs(forward) - p.max_speed
    over = (excess > 0.0) & (np.sign(forward) * np.asarray(descent, dtype=float) > 0.0)
    if not np.count_nonzero(over):
        return left, right
    cut = np.where(over, np.sign(forward) * p.speed_hold_gain * excess / p.wheel_radius, 0.0)
    limit = p.max_wheel_speed
    return _clip(left - cut, -limit, limit), _clip(right - cut, -limit, limit)
