"""Dynamics backends: how commanded wheel speeds become motion.

``MujocoBackend`` (``run.dynamics = "mujoco"``) steps MuJoCo's rigid-body and contact dynamics.
The seam for the thesis's kinematic model (§5.1, robots placed on the terrain surface each
tick) is the ``Backend`` protocol: the simulation loop only uses these methods, so a kinematic
backend needs no change to controllers or sensors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol

import mujoco
import numpy as np

from mjswarm.world.arena import World

_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_INERTIA,
)


class Unstable(RuntimeError):
    """The simulation went unstable (NaN state or a MuJoCo warning); ``reason`` says which."""

    def __init__(self, reason: str) -> None:
        super().__init__(reason)
        self.reason = reason


@dataclass
class RobotState:
    """All robots' state, vectorised: ``position`` (n,3) m of the axle midpoint, ``yaw`` (n,)
    rad, ``heading`` (n,3) chassis forward unit vectors, ``velocity`` (n,3) m/s,
    ``wheel_speeds`` (n,2) rad/s, ``chassis_contact`` (n,) bool."""

    position: np.ndarray
    yaw: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray
    wheel_speeds: np.ndarray
    chassis_contact: np.ndarray


class Backend(Protocol):
    """What the simulation loop needs from a dynamics backend."""

    model: mujoco.MjModel
    data: mujoco.MjData

    def set_wheels(self, wheels: np.ndarray) -> None: ...  # (n, 2) rad/s

    def advance(self, substeps: int) -> None: ...  # one control tick

    def scale_motor(self, robot: int, wheels: np.ndarray, factor: float) -> None: ...

    def state(self) -> RobotState: ...

    energy: np.ndarray  # (n,) J
    collisions: np.ndarray  # (n,) distinct chassis contact events


class MujocoBackend:
    """Steps a compiled world in MuJoCo; accounts energy and chassis collisions per robot.

    Energy is ∫ Σ|τ·ω| dt over each robot's wheel actuators (J). A collision is a chassis
    contact with an obstacle, wall or another chassis that begins after at least
    ``COLLISION_GAP`` s without one (so the bounces of one impact count once).
    """

    COLLISION_GAP = 0.5  # s

    def __init__(self, world: World, model: mujoco.MjModel | None = None) -> None:
        self.model = model if model is not None else world.compile()
        self.data = mujoco.MjData(self.model)
        m = self.model
        n = len(world.robots)
        self.n = n
        names = [r.name for r in world.robots]
        self.body = np.array([m.body(f"{s}/chassis").id for s in names])
        self.root_jnt = np.array([m.body_jntadr[m.body(f"{s}/").id] for s in names])
        self.qpos_adr = m.jnt_qposadr[self.root_jnt]
        self.qvel_adr = m.jnt_dofadr[self.root_jnt]
        self.act = np.array(
            [[m.actuator(f"{s}/wheel_{side}").id for side in ("left", "right")] for s in names]
        )
        wj = np.array(
            [[m.joint(f"{s}/wheel_{side}").id for side in ("left", "right")] for s in names]
        )
        self.wheel_dof = m.jnt_dofadr[wj]
        self.chassis_geom = np.array([m.geom(f"{s}/chassis").id for s in names])
        # map geom id -> robot index for chassis geoms (-1 elsewhere)
        self._geom_robot = np.full(m.ngeom, -1)
        self._geom_robot[self.chassis_geom] = np.arange(n)
        self.energy = np.zeros(n)
        self.collisions = np.zeros(n, dtype=int)
        self._last_contact = np.full(n, -np.inf)
        self._tick_contact = np.zeros(n, dtype=bool)
        self._warn_seen = {w: 0 for w in _WARNINGS}
        self._nominal_gain = m.actuator_gainprm[self.act, 0].copy()  # (n, 2)
        self._nominal_forcerange = m.actuator_forcerange[self.act].copy()  # (n, 2, 2)
        mujoco.mj_forward(m, self.data)

    # -- control ---------------------------------------------------------------------------
    def set_wheels(self, wheels: np.ndarray) -> None:
        """Commanded wheel speeds (n, 2) in rad/s, left then right."""
        self.data.ctrl[self.act] = wheels

    def scale_motor(self, robot: int, wheels: np.ndarray, factor: float) -> None:
        """Motor degradation (Table 17 "physical error") as physics: the selected wheels' motors
        keep ``factor`` of their drive — the velocity actuator's gain (kv on the command) and its
        torque limit — while the back-EMF damping term (biasprm) stays. With no load the wheel
        then settles at ``factor`` × the commanded speed; on a slope it stalls earlier.
        ``factor`` 1 restores the nominal motor."""
        m = self.model
        for w in np.flatnonzero(wheels):
            a = self.act[robot, w]
            m.actuator_gainprm[a, 0] = self._nominal_gain[robot, w] * factor
            m.actuator_forcerange[a] = self._nominal_forcerange[robot, w] * factor

    def advance(self, substeps: int) -> None:
        """Step the physics ``substeps`` times; raises Unstable on NaN or a MuJoCo warning."""
        m, d = self.model, self.data
        dt = m.opt.timestep
        self._tick_contact[:] = False
        for _ in range(substeps):
            mujoco.mj_step(m, d)
            power = np.abs(d.actuator_force[self.act] * d.qvel[self.wheel_dof])
            self.energy += power.sum(axis=1) * dt
            self._account_contacts()
        self._check_stable()

    def _account_contacts(self) -> None:
        d = self.data
        now = np.zeros(self.n, dtype=bool)
        if d.ncon:
            g = d.contact.geom[: d.ncon]
            hit = self._geom_robot[g]  # (ncon, 2)
            hit = hit[hit >= 0]
            now[hit] = True
        t = d.time
        self.collisions += now & (t - self._last_contact > self.COLLISION_GAP)
        self._last_contact[now] = t
        self._tick_contact |= now

    def _check_stable(self) -> None:
        d = self.data
        for w in _WARNINGS:
            count = d.warning[w].number
            if count > self._warn_seen[w]:
                self._warn_seen[w] = count
                raise Unstable(f"MuJoCo warning {mujoco.mjtWarning(w).name} at t={d.time:.3f} s")
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise Unstable(f"non-finite state at t={d.time:.3f} s")

    # -- state -----------------------------------------------------------------------------
    def state(self) -> RobotState:
        d = self.data
        pos = d.xpos[self.body].copy()
        xmat = d.xmat[self.body].reshape(-1, 3, 3)
        heading = xmat[:, :, 0].copy()
        yaw = np.arctan2(heading[:, 1], heading[:, 0])
        vel = d.qvel[self.qvel_adr[:, None] + np.arange(3)].copy()
        wheels = d.qvel[self.wheel_dof].copy()
        return RobotState(pos, yaw, heading, vel, wheels, self._tick_contact.copy())
