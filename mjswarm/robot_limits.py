"""What the robot model can physically do on a slope: how steep it can climb and stand, and
at what tilt it falls over (thesis §3.2.3.7's slope limit α_s_thr, made to match the robot).

All numbers come from the compiled robot model (``models/robots/diffdrive.xml``): total mass,
centre of mass, driven-wheel radius and torque limits, contact points and frictions. On a
slope of angle θ, driving straight up, the robot needs a traction force m·g·sin θ (N):

- **drive**: the wheel motors give at most Σ τ_max / r N, so θ_drive = asin(Σ τ_max / (r·m·g));
- **grip**: the driven wheels carry a fraction w of the weight (the rest is on the frictionless
  casters) and grip with μ (MuJoCo's default combines two geoms' frictions by their maximum),
  so θ_grip = atan(μ·w);
- **tip**: the centre of mass, h m above the ground, stays inside the support polygon up to
  θ_tip = atan(d / h), d the shortest horizontal distance (m) from the centre of mass to the
  polygon's edge (half the wheel track sideways, the caster's reach lengthwise).

The slope limit is min(θ_drive, θ_grip, θ_tip): the steepest slope the robot can climb and hold.
The tip angle θ_tip is also the tilt past which a robot is *tipped* (``mjswarm.tipping``).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from mjswarm.paths import ROBOT_XML
from mjswarm.world.terrain import TERRAIN_FRICTION

if TYPE_CHECKING:
    from mjswarm.scenario import Scenario

GRAVITY = 9.81  # m/s²


@dataclass(frozen=True)
class SlopeLimits:
    """The robot's slope limits in degrees (see the module doc) and the model numbers they come
    from: ``mass`` kg, ``wheel_radius`` m, ``drive_torque`` N·m (all driven wheels together),
    ``friction`` μ, ``wheel_load`` w (fraction of the weight on the driven wheels),
    ``com_height`` m above flat ground, ``support`` m (CoM to the nearest support edge)."""

    drive: float
    grip: float
    tip: float
    mass: float
    wheel_radius: float
    drive_torque: float
    friction: float
    wheel_load: float
    com_height: float
    support: float

    @property
    def climb(self) -> float:
        """The steepest slope (deg) the robot can climb and stand on: min(drive, grip, tip)."""
        return min(self.drive, self.grip, self.tip)


def slope_limits_of(
    mass: float,
    wheel_radius: float,
    drive_torque: float,
    friction: float,
    wheel_load: float,
    com_height: float,
    support: float,
) -> SlopeLimits:
    """The slope limits (deg) of a wheeled robot from its physical numbers (units as in
    :class:`SlopeLimits`)."""
    drive = math.asin(min(1.0, drive_torque / (wheel_radius * mass * GRAVITY)))
    grip = math.atan(friction * wheel_load)
    tip = math.atan2(support, com_height)
    return SlopeLimits(
        *(math.degrees(a) for a in (drive, grip, tip)),
        mass,
        wheel_radius,
        drive_torque,
        friction,
        wheel_load,
        com_height,
        support,
    )


@lru_cache(maxsize=1)
def robot_slope_limits() -> SlopeLimits:
    """The slope limits of ``models/robots/diffdrive.xml``, computed from its compiled model
    standing on flat ground: wheels are the geoms of bodies whose joint drives an actuator,
    casters the other sphere geoms that touch the ground."""
    m = mujoco.MjModel.from_xml_path(str(ROBOT_XML))
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    root = 1  # the chassis: the robot's only child of the world body
    mass = float(m.body_subtreemass[root])
    com = d.subtree_com[root].copy()
    driven = {int(m.jnt_bodyid[j]) for j in m.actuator_trnid[:, 0]}
    wheel_geoms = [g for g in range(m.ngeom) if int(m.geom_bodyid[g]) in driven]
    torque = float(sum(m.actuator_forcerange[a, 1] for a in range(m.nu)))
    radius = float(np.mean([m.geom_size[g, 0] for g in wheel_geoms]))
    ground_z = min(
        float(d.geom_xpos[g, 2] - m.geom_size[g, 0])
        for g in range(m.ngeom)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
    )
    casters = [
        g
        for g in range(m.ngeom)
        if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE
        and g not in wheel_geoms
        and abs(float(d.geom_xpos[g, 2] - m.geom_size[g, 0]) - ground_z) < 1e-6
    ]
    wheel_xy = d.geom_xpos[wheel_geoms, :2]
    caster_xy = d.geom_xpos[casters, :2]
    axle_x = float(wheel_xy[:, 0].mean())
    # the caster on the centre of mass's side carries the share the lever rule gives it
    ahead = caster_xy[:, 0] - axle_x
    side = ahead[np.sign(ahead) == (np.sign(com[0] - axle_x) or 1.0)]
    reach = float(np.min(np.abs(side))) if side.size else math.inf
    wheel_load = 1.0 - abs(float(com[0]) - axle_x) / reach if math.isfinite(reach) else 1.0
    friction = max(float(m.geom_friction[wheel_geoms, 0].max()), TERRAIN_FRICTION[0])
    half_track = float(np.abs(wheel_xy[:, 1] - com[1]).min())
    lengthwise = float(np.abs(caster_xy[:, 0] - com[0]).min()) if len(casters) else 0.0
    return slope_limits_of(
        mass,
        radius,
        torque,
        friction,
        wheel_load,
        float(com[2]) - ground_z,
        min(half_track, lengthwise),
    )


def with_robot_limits(scenario: Scenario) -> Scenario:
    """``scenario`` with the robot-derived defaults filled in: ``sensors.slope_limit`` None
    becomes the robot's climb limit (deg); an explicit value is kept."""
    sensors = scenario.sensors
    if sensors.slope_limit is not None:
        return scenario
    limit = round(robot_slope_limits().climb, 2)
    return dataclasses.replace(scenario, sensors=dataclasses.replace(sensors, slope_limit=limit))
