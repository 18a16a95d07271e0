"""The differential-drive robot model and how it is attached to the arena (thesis §3.1).

Each robot is a copy of ``models/robots/diffdrive.xml`` attached with its own name scope
``robot{i}/`` and a free joint. Its role is its primary sensor type; it may or may not carry a
communication unit.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from dm_control import mjcf

from mjswarm.paths import ROBOT_XML
from mjswarm.types import DiffDriveParams

# Colours by primary sensor type (role), cycled.
ROLE_RGBA = (
    (0.20, 0.45, 0.80, 1.0),
    (0.85, 0.40, 0.15, 1.0),
    (0.25, 0.65, 0.30, 1.0),
    (0.60, 0.30, 0.70, 1.0),
)

# Geometry of models/robots/diffdrive.xml, in m.
WHEEL_RADIUS = 0.1
TRACK_WIDTH = 0.5
AXLE_HEIGHT = WHEEL_RADIUS  # body origin height above flat ground at rest
CHASSIS_HALF_EXTENTS = (0.3, 0.18, 0.075)
CHASSIS_RADIUS = 0.45  # plan-view radius enclosing chassis and wheels (for keepouts)


@dataclass(frozen=True)
class RobotSpec:
    """One robot: id, start pose (x, y, yaw in rad; z comes from the terrain), primary sensor
    type (its role) and whether it has a communication unit."""

    robot_id: int
    x: float
    y: float
    yaw: float
    primary_type: int
    comm_unit: bool

    @property
    def name(self) -> str:
        return f"robot{self.robot_id}"


def drive_params(max_speed: float, max_turn_rate: float) -> DiffDriveParams:
    """Low-level controller parameters that match the robot model."""
    return DiffDriveParams(
        wheel_radius=WHEEL_RADIUS,
        track_width=TRACK_WIDTH,
        max_speed=max_speed,
        max_turn_rate=max_turn_rate,
    )


def robot_mjcf(spec: RobotSpec, max_speed: float) -> mjcf.RootElement:
    """A robot's MJCF, named ``robot{i}``, coloured by role, wheel-speed range set for
    ``max_speed`` (m/s)."""
    root = mjcf.from_path(str(ROBOT_XML))
    root.model = spec.name
    root.find("geom", "chassis").rgba = ROLE_RGBA[spec.primary_type % len(ROLE_RGBA)]
    wmax = max_speed / WHEEL_RADIUS
    for act in root.actuator.all_children():
        act.ctrllimited = True
        act.ctrlrange = (-wmax, wmax)
    return root


def attach_robot(
    arena: mjcf.RootElement, spec: RobotSpec, ground: float, normal: np.ndarray, max_speed: float
) -> mjcf.Element:
    """Attach a robot standing on the terrain at (x, y) — ground height ``ground`` m, unit
    surface normal ``normal`` (3,) — with heading ``yaw`` and a free joint; returns the frame.
    The chassis z axis is the normal and the axle one wheel radius off the surface (plus 5 mm),
    so a robot on a slope starts at rest instead of falling onto it."""
    frame = arena.attach(robot_mjcf(spec, max_speed))
    quat, _, _ = standing_frames(np.asarray(normal, dtype=float)[None], np.array([spec.yaw]))
    frame.pos = (spec.x, spec.y, ground + (AXLE_HEIGHT + 0.005) / float(normal[2]))
    frame.quat = tuple(quat[0])
    frame.add("freejoint")
    return frame


def standing_frames(
    normal: np.ndarray, yaw: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orientation of robots standing on surfaces with unit normals ``normal`` (k, 3), heading
    azimuth ``yaw`` (k,) rad: quaternions (k, 4) w x y z, headings and lateral (left) axes
    (k, 3). The rotation is Rz(yaw)·Ry(pitch)·Rx(roll) with pitch and roll such that the
    chassis z axis is the normal."""
    c, s = np.cos(yaw), np.sin(yaw)
    nx = c * normal[:, 0] + s * normal[:, 1]  # normal in the yawed frame
    ny = c * normal[:, 1] - s * normal[:, 0]
    nz = normal[:, 2]
    pitch = np.arctan2(nx, nz)
    roll = np.arctan2(-ny, np.hypot(nx, nz))
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    heading = np.column_stack([c * cp, s * cp, -sp])
    lateral = np.column_stack([c * sp * sr - s * cr, s * sp * sr + c * cr, cp * sr])
    cy2, sy2 = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    cp2, sp2 = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cr2, sr2 = np.cos(0.5 * roll), np.sin(0.5 * roll)
    quat = np.column_stack(
        [
            cr2 * cp2 * cy2 + sr2 * sp2 * sy2,
            sr2 * cp2 * cy2 - cr2 * sp2 * sy2,
            cr2 * sp2 * cy2 + sr2 * cp2 * sy2,
            cr2 * cp2 * sy2 - sr2 * sp2 * cy2,
        ]
    )
    return quat, heading, lateral
