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
from mjswarm.world.groups import GROUP_TERRAIN

#: warnings after which MuJoCo resets the data to the model's initial state (automatic reset)
_RESETTING = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)
_WARNINGS = (
    *_RESETTING,
    mujoco.mjtWarning.mjWARN_BADCTRL,
    mujoco.mjtWarning.mjWARN_CONTACTFULL,
    mujoco.mjtWarning.mjWARN_CNSTRFULL,
    mujoco.mjtWarning.mjWARN_INERTIA,
)


class Unstable(RuntimeError):
    """The simulation went unstable (NaN state or a MuJoCo warning); ``reason`` says which,
    ``time`` (s) when the first bad state arose and ``robot`` whose state it was (None: not
    known)."""

    def __init__(self, reason: str, time: float | None = None, robot: int | None = None) -> None:
        super().__init__(reason)
        self.reason, self.time, self.robot = reason, time, robot


@dataclass
class RobotState:
    """All robots' state, vectorised: ``position`` (n,3) m of the axle midpoint, ``yaw`` (n,)
    rad, ``heading`` (n,3) chassis forward unit vectors, ``velocity`` (n,3) m/s,
    ``wheel_speeds`` (n,2) rad/s, ``chassis_contact`` (n,) bool (with an obstacle, wall or
    robot; not the ground), ``quat`` (n,4) chassis orientation w, x, y, z."""

    position: np.ndarray
    yaw: np.ndarray
    heading: np.ndarray
    velocity: np.ndarray
    wheel_speeds: np.ndarray
    chassis_contact: np.ndarray
    quat: np.ndarray

    @property
    def up_z(self) -> np.ndarray:
        """(n,) z component of each chassis's up axis: 1 upright on level ground, cos of the
        tilt in general, negative upside down."""
        q = self.quat
        return 1.0 - 2.0 * (q[:, 1] * q[:, 1] + q[:, 2] * q[:, 2])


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
    contact with an obstacle, wall or another chassis (not the ground) that begins after at least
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
        self._is_chassis = self._geom_robot >= 0  # (ngeom,) bool
        self._is_ground = m.geom_group == GROUP_TERRAIN  # (ngeom,) bool
        # gather indices for state(): chassis heading (xmat column 0) and root linear velocity
        self._heading_idx = (self.body[:, None] * 9 + np.array([0, 3, 6])).ravel()
        self._vel_idx = self.qvel_adr[:, None] + np.arange(3)  # (n, 3)
        self._warn_idx = np.array([int(w) for w in _WARNINGS])
        self.energy = np.zeros(n)
        self.collisions = np.zeros(n, dtype=int)
        self._last_contact = np.full(n, -np.inf)
        self._tick_contact = np.zeros(n, dtype=bool)
        self._warn_seen = {w: 0 for w in _WARNINGS}
        self._warn_counts: list[int] | None = None  # _WARNINGS' counters at the last clean check
        # which robot each dof / qpos entry belongs to (-1: none), to name the one gone bad
        root_robot = np.full(m.nbody, -1)
        root_robot[[m.body(f"{s}/").id for s in names]] = np.arange(n)
        body_robot = root_robot[m.body_rootid]
        self._dof_robot = body_robot[m.dof_bodyid]
        width = {int(mujoco.mjtJoint.mjJNT_FREE): 7, int(mujoco.mjtJoint.mjJNT_BALL): 4}
        self._qpos_robot = np.full(m.nq, -1)
        for j in range(m.njnt):
            adr = m.jnt_qposadr[j]
            self._qpos_robot[adr : adr + width.get(int(m.jnt_type[j]), 1)] = body_robot[
                m.jnt_bodyid[j]
            ]
        # the state at the start of the tick: replayed to find the first bad substep
        self._state_spec = mujoco.mjtState.mjSTATE_INTEGRATION
        self._tick_state = np.empty(mujoco.mj_stateSize(m, self._state_spec))
        self._substeps = 1
        self._nominal_gain = m.actuator_gainprm[self.act, 0].copy()  # (n, 2)
        self._nominal_forcerange = m.actuator_forcerange[self.act].copy()  # (n, 2, 2)
        mujoco.mj_forward(m, self.data)
        mujoco.mj_getState(m, self.data, self._tick_state, self._state_spec)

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
        force = np.empty((substeps, self.n, 2))  # wheel actuator torque τ per substep, N·m
        omega = np.empty((substeps, self.n, 2))  # wheel joint speed ω per substep, rad/s
        mujoco.mj_getState(m, d, self._tick_state, self._state_spec)
        self._substeps = substeps
        for k in range(substeps):
            mujoco.mj_step(m, d)
            force[k] = d.actuator_force[self.act]
            omega[k] = d.qvel[self.wheel_dof]
            self._account_contacts()
        self._add_energy(force, omega, dt)
        self._check_stable()

    def _add_energy(self, force: np.ndarray, omega: np.ndarray, dt: float) -> None:
        """Add Σ|τ·ω|·dt (J) of each substep of ``force``, ``omega`` (substeps, n, 2) to the
        robots' energy, substep after substep (the same sums, in the same order, as adding each
        substep's power right after it was stepped)."""
        power = np.abs(force * omega).sum(axis=2) * dt  # (substeps, n) J per substep
        for row in power:
            self.energy += row

    def _account_contacts(self) -> None:
        """Count chassis contacts of the substep just stepped (at ``data.time`` s)."""
        d = self.data
        geoms = d.contact.geom  # (ncon, 2)
        if not np.count_nonzero(self._is_chassis[geoms]):
            return  # no chassis touches anything: nothing to count or remember
        ground = self._is_ground[geoms].any(axis=1)
        if ground.any():  # a chassis resting on the ground is no collision
            geoms = geoms[~ground]
            if not np.count_nonzero(self._is_chassis[geoms]):
                return
        now = np.zeros(self.n, dtype=bool)
        hit = self._geom_robot[geoms]  # (ncon, 2)
        now[hit[hit >= 0]] = True
        t = d.time
        self.collisions += now & (t - self._last_contact > self.COLLISION_GAP)
        self._last_contact[now] = t
        self._tick_contact |= now

    def _check_stable(self) -> None:
        """Raise Unstable on a MuJoCo warning not seen before or a non-finite qpos/qvel."""
        d = self.data
        counts = d.warning.number[self._warn_idx].tolist()
        if counts != self._warn_counts:  # a warning counter moved since the last clean check
            for w in _WARNINGS:
                count = d.warning[w].number
                if count > self._warn_seen[w]:
                    self._warn_seen[w] = count
                    name = mujoco.mjtWarning(w).name
                    if w in _RESETTING:
                        self._raise_reset(w, name)  # returns only if the replay stays good
                    raise Unstable(f"MuJoCo warning {name} at t={d.time:.3f} s", d.time)
            self._warn_counts = counts
        if not (np.isfinite(d.qpos).all() and np.isfinite(d.qvel).all()):
            raise Unstable(f"non-finite state at t={d.time:.3f} s", d.time)

    def _raise_reset(self, w: int, name: str) -> None:
        """A bad qpos/qvel/qacc made MuJoCo reset the data in this tick: replay the tick from
        its first substep to the one that went bad, leave the data at the last good state
        before it, and raise Unstable with that step's time and the robot whose state was bad.
        Returns, the data as it was, if the replay stays good (the counter was moved by hand)."""
        m, d = self.model, self.data
        info = int(d.warning[w].lastinfo)  # a qpos index (BADQPOS) or a dof index
        owner = self._qpos_robot if w == mujoco.mjtWarning.mjWARN_BADQPOS else self._dof_robot
        robot = int(owner[info]) if 0 <= info < len(owner) else -1
        spec = self._state_spec
        now, good = np.empty_like(self._tick_state), np.empty_like(self._tick_state)
        mujoco.mj_getState(m, d, now, spec)
        counts = [d.warning[v].number for v in _WARNINGS]
        mujoco.mj_setState(m, d, self._tick_state, spec)
        flags = m.opt.disableflags
        m.opt.disableflags = flags | mujoco.mjtDisableBit.mjDSBL_AUTORESET  # count, not reset
        bad = False
        try:
            for _ in range(self._substeps):  # the replay repeats the tick: it goes bad again
                mujoco.mj_getState(m, d, good, spec)
                before = [d.warning[v].number for v in _RESETTING]
                mujoco.mj_step(m, d)
                if [d.warning[v].number for v in _RESETTING] != before:
                    bad = True
                    break
        finally:
            m.opt.disableflags = flags
            for v, c in zip(_WARNINGS, counts, strict=True):
                d.warning[v].number = c  # the replay's own warnings are no news
        mujoco.mj_setState(m, d, good if bad else now, spec)
        mujoco.mj_forward(m, d)
        if not bad:
            return
        who = f" in robot {robot}'s state" if robot >= 0 else ""
        raise Unstable(
            f"MuJoCo warning {name} at t={d.time:.3f} s{who} (the last good state is kept)",
            d.time,
            robot if robot >= 0 else None,
        )

    # -- state -----------------------------------------------------------------------------
    def state(self) -> RobotState:
        """The robots' state now, in fresh arrays (see ``RobotState``)."""
        d = self.data
        pos = d.xpos[self.body]
        heading = np.take(d.xmat, self._heading_idx).reshape(self.n, 3)  # xmat column 0
        yaw = np.arctan2(heading[:, 1], heading[:, 0])
        vel = d.qvel[self._vel_idx]
        wheels = d.qvel[self.wheel_dof]
        quat = d.xquat[self.body]
        return RobotState(pos, yaw, heading, vel, wheels, self._tick_contact.copy(), quat)
