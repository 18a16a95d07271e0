"""Kinematic dynamics backend (``run.dynamics = "kinematic"``): the thesis's own motion model.

Thesis §5.1 and §7.4: "there is no physical model of the robot dynamics in the simulator.
Robots are simply assumed to be box shaped with perfect kinematics." Each control tick a robot
moves exactly as its wheels command, along an arc on the terrain's tangent plane, and is put
back on the surface: axle midpoint one wheel radius from the hfield triangle under it, chassis
z axis on the triangle's normal, chassis x axis on the heading (whose plan-view azimuth is the
robot's yaw). Each robot is a jointless mocap body (``mjswarm.robot``: MuJoCo builds a swarm of
them in near linear time, jointed robots in quadratic time), placed through ``mocap_pos`` /
``mocap_quat`` and ``mj_kinematics``; the sensors cast their rays against the same obstacles
and terrain as with the MuJoCo backend.

Kinematic equivalents of the dynamics-only features (docs/thesis-notes.md):

- **collisions**: overlap is collision, measured with MuJoCo's own collision functions on the
  chassis boxes (``mjswarm.chassis_contacts``: the distances ``mj_collision`` gives jointed
  robots). A robot's *clearance* is the distance from its chassis to the nearest
  obstacle, wall or other chassis. A move that translates the robot is refused when it would
  bring the chassis closer than ``SKIN`` (and closer than it already was); a turn in place is
  refused only when it would overlap. A refused robot turns in place if it can, else stays;
  it has chassis contact this tick (so has any robot it was refused against), and contact
  events are debounced as in ``MujocoBackend``. ``SKIN`` is the chassis's corner excess, so a
  robot stopped face-on can always turn away.
- **motor degradation**: ``speed_scale`` (n, 2) multiplies each wheel's commanded speed
  (``scale_motor``, the call ``mjswarm.faults`` makes on either backend).
- **energy**: the motor work needed to follow the kinematic path with the robot model's own
  losses: wheel-hinge damping ``b·ω²`` per wheel, plus the size of every change of kinetic
  (translation, yaw, wheel spin) and potential energy (motors both drive and brake, as
  ``MujocoBackend`` counts ``|τ·ω|``). Masses and inertias come from the compiled jointed robot
  (``robot_constants``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache

import mujoco
import numpy as np

from mjswarm.chassis_contacts import ChassisContacts
from mjswarm.dynamics import MujocoBackend, RobotState, Unstable
from mjswarm.robot import (
    CHASSIS_HALF_EXTENTS,
    TRACK_WIDTH,
    WHEEL_RADIUS,
    robot_template,
    standing_frames,
)
from mjswarm.world.arena import World

GRAVITY = 9.81  # m/s², for the potential-energy term
# m: how much further the chassis corners reach than its front face when it turns in place
SKIN = math.hypot(CHASSIS_HALF_EXTENTS[0], CHASSIS_HALF_EXTENTS[1]) - CHASSIS_HALF_EXTENTS[0]
_TOL = 1e-9  # m
# m: longest move per collision test, under the 1.1 m a chassis (0.6 m) must jump to pass a
# 0.5 m wall; a tick at 2.5 m/s and 10 Hz is one 0.25 m move
MAX_STEP = 0.5


@dataclass(frozen=True)
class RobotConstants:
    """What the energy equivalent and the wheel clamp need of the jointed robot model:
    ``mass`` kg (the whole robot), ``yaw_inertia`` kg·m² (about its z axis through the axle
    midpoint), per wheel ``wheel_inertia`` kg·m² (about the axle, armature included) and
    ``wheel_damping`` N·m·s/rad, and ``wheel_max`` rad/s (the wheel actuators' range)."""

    mass: float
    yaw_inertia: float
    wheel_inertia: float
    wheel_damping: float
    wheel_max: float


@lru_cache(maxsize=4)
def robot_constants(max_speed: float) -> RobotConstants:
    """The constants of one jointed robot (the MuJoCo backend's, ``max_speed`` m/s) standing
    level at the origin: the diagonal of its joint-space inertia ``dof_M0``."""
    tpl = robot_template(max_speed)
    body = tpl.body.format(name="robot0", pos="0 0 0", quat="1 0 0 0", rgba="1 1 1 1")
    m = mujoco.MjModel.from_xml_string(
        f"<mujoco><default>{tpl.defaults}</default><worldbody>{body}</worldbody>"
        f"<actuator>{tpl.actuators.format(name='robot0')}</actuator></mujoco>"
    )
    root = m.jnt_dofadr[m.body_jntadr[m.body("robot0/").id]]
    wheel = m.jnt_dofadr[m.joint("robot0/wheel_left").id]
    return RobotConstants(
        float(m.dof_M0[root]),
        float(m.dof_M0[root + 5]),
        float(m.dof_M0[wheel]),
        float(m.dof_damping[wheel]),
        float(m.actuator_ctrlrange[m.actuator("robot0/wheel_left").id, 1]),
    )


def twist_from_wheels(
    wheels: np.ndarray, wheel_radius: float = WHEEL_RADIUS, track_width: float = TRACK_WIDTH
) -> tuple[np.ndarray, np.ndarray]:
    """Wheel speeds (n, 2) rad/s, left then right → forward speed v (n,) m/s and turn rate
    ω (n,) rad/s about the terrain normal (inverse of ``controllers.lowlevel.wheels_from_twist``)."""
    w = np.asarray(wheels, dtype=float)
    v = 0.5 * wheel_radius * (w[:, 0] + w[:, 1])
    omega = wheel_radius * (w[:, 1] - w[:, 0]) / track_width
    return v, omega


class KinematicBackend:
    """Moves every robot kinematically (thesis §5.1) in a world built for it (jointless mocap
    robots: ``run.dynamics = "kinematic"``); same interface as ``MujocoBackend`` (``model``,
    ``data``, ``n``, ``set_wheels``, ``advance``, ``state``, ``scale_motor``, ``energy`` J,
    ``collisions``), plus ``speed_scale`` (n, 2), ``mocap`` (n,) the robots' mocap ids and
    ``place``.

    The backend never steps physics: ``contacts`` measures chassis against obstacles, walls or
    other chassis, with a margin of ``SKIN`` on each chassis (the distances the overlap test
    needs).
    """

    COLLISION_GAP = MujocoBackend.COLLISION_GAP  # s, same debounce as the MuJoCo backend

    def __init__(self, world: World, model: mujoco.MjModel | None = None) -> None:
        self.model = model if model is not None else world.compile()
        self.data = mujoco.MjData(self.model)
        self.terrain = world.terrain
        m = self.model
        n = len(world.robots)
        self.n = n
        self.body = np.array([m.body(f"{r.name}/chassis").id for r in world.robots], dtype=int)
        self.mocap = m.body_mocapid[self.body]
        if (self.mocap < 0).any():
            raise ValueError(
                "the kinematic backend needs a world built for it (run.dynamics = 'kinematic')"
            )
        self.chassis_geom = np.array(
            [m.geom(f"{r.name}/chassis").id for r in world.robots], dtype=int
        )
        m.geom_margin[self.chassis_geom] = SKIN
        mujoco.mj_kinematics(m, self.data)  # the static obstacles' poses, for the broad phase
        self.contacts = ChassisContacts(m, self.data, self.chassis_geom)
        c = robot_constants(world.scenario.swarm.max_speed)
        self._mass = np.full(n, c.mass)
        self._yaw_inertia = np.full(n, c.yaw_inertia)
        self._wheel_inertia = np.full((n, 2), c.wheel_inertia)
        self._wheel_damping = np.full((n, 2), c.wheel_damping)
        self._wheel_max = c.wheel_max
        self.speed_scale = np.ones((n, 2))
        self.energy = np.zeros(n)
        self.collisions = np.zeros(n, dtype=int)
        self._last_contact = np.full(n, -np.inf)
        self._tick_contact = np.zeros(n, dtype=bool)
        self._wheels = np.zeros((n, 2))
        self._applied = np.zeros((n, 2))
        self._kinetic = np.zeros(n)
        self.place(
            np.array([[r.x, r.y] for r in world.robots], dtype=float).reshape(n, 2),
            np.array([r.yaw for r in world.robots], dtype=float),
        )

    # -- placement on the terrain -----------------------------------------------------------
    def _standing(
        self, xy: np.ndarray, yaw: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Free-joint qpos rows (k, 7), headings and lateral axes (k, 3) of robots standing on
        the terrain at plan positions ``xy`` (k, 2) m with heading azimuth ``yaw`` (k,) rad."""
        x, y = xy[:, 0], xy[:, 1]
        normal = np.asarray(self.terrain.normal(x, y)).reshape(-1, 3)
        ground = np.asarray(self.terrain.height(x, y), dtype=float).reshape(-1)
        quat, heading, lateral = standing_frames(normal, yaw)
        q = np.empty((len(xy), 7))
        q[:, 0], q[:, 1] = x, y
        q[:, 2] = ground + WHEEL_RADIUS / normal[:, 2]  # one wheel radius from the triangle's plane
        q[:, 3:] = quat
        return q, heading, lateral

    def place(self, xy: np.ndarray, yaw: np.ndarray) -> None:
        """Put every robot at rest on the terrain at plan position ``xy`` (n, 2) m with heading
        azimuth ``yaw`` (n,) rad (no collision test: overlaps are kept until moved out)."""
        self._xy = np.array(xy, dtype=float).reshape(self.n, 2)
        self._yaw = np.array(yaw, dtype=float).reshape(self.n)
        q, self._heading, self._lateral = self._standing(self._xy, self._yaw)
        self._set_pose(slice(None), q)
        self._velocity = np.zeros((self.n, 3))
        self._kinetic = np.zeros(self.n)
        mujoco.mj_kinematics(self.model, self.data)
        self._clear = self.contacts.clearance(np.ones(self.n, dtype=bool))[0]

    # -- control ---------------------------------------------------------------------------
    def set_wheels(self, wheels: np.ndarray) -> None:
        """Commanded wheel speeds (n, 2) in rad/s, left then right, clamped to the actuators'
        control range (the robot model's actuators', as MuJoCo clamps ``ctrl``); raises
        Unstable on a non-finite command."""
        w = np.asarray(wheels, dtype=float).reshape(self.n, 2)
        if not np.isfinite(w).all():
            bad = int(np.flatnonzero(~np.isfinite(w).all(axis=1))[0])
            raise Unstable(f"non-finite wheel command for robot {bad} at t={self.data.time:.3f} s")
        self._wheels = np.clip(w, -self._wheel_max, self._wheel_max)

    def scale_motor(self, robot: int, wheels: np.ndarray, factor: float) -> None:
        """Motor degradation (Table 17) as kinematics: the selected wheels (2,) bool of robot
        ``robot`` turn at ``factor`` × their commanded speed (``speed_scale``); 1 restores."""
        self.speed_scale[robot, np.asarray(wheels, dtype=bool)] = factor

    def advance(self, substeps: int) -> None:
        """Move every robot for one control tick (``substeps`` steps of ``model.opt.timestep``):
        the exact arc at constant (v, ω) on the tangent plane, then back onto the terrain;
        refused moves become turns in place or stops (see the module doc). A tick whose fastest
        robot would move more than ``MAX_STEP`` is split into equal moves (no tunnelling)."""
        m, d = self.model, self.data
        dt = substeps * m.opt.timestep
        wheels = self._wheels * self.speed_scale
        v, omega = twist_from_wheels(wheels)
        parts = max(1, math.ceil(float(np.max(np.abs(v), initial=0.0)) * dt / MAX_STEP))
        pos0 = d.mocap_pos[self.mocap]
        touched = np.zeros(self.n, dtype=bool)
        for _ in range(parts):
            touched |= self._move(wheels, v, omega, dt / parts)
        pos = d.mocap_pos[self.mocap]
        self._velocity = (pos - pos0) / dt
        self._applied = wheels
        d.time += dt
        self._tick_contact = touched
        gap = max(self.COLLISION_GAP, dt + _TOL)  # contact in consecutive ticks continues
        self.collisions += touched & (d.time - self._last_contact > gap)
        self._last_contact[touched] = d.time

    def _move(self, wheels: np.ndarray, v: np.ndarray, omega: np.ndarray, dt: float) -> np.ndarray:
        """One move of ``dt`` s at (v, ω) (n,) with overlap refusal; returns chassis contact (n,)."""
        m, d = self.model, self.data
        xy0, yaw0, h0, l0 = self._xy, self._yaw, self._heading, self._lateral
        q0 = self.poses()
        turn = omega * dt
        small = np.abs(turn) < 1e-9
        safe = np.where(small, 1.0, omega)
        fwd = np.where(small, v * dt, v * np.sin(turn) / safe)
        side = np.where(small, 0.5 * v * dt * turn, v * (1.0 - np.cos(turn)) / safe)
        xy1 = xy0 + h0[:, :2] * fwd[:, None] + l0[:, :2] * side[:, None]
        h_turned = h0 * np.cos(turn)[:, None] + l0 * np.sin(turn)[:, None]
        yaw1 = np.arctan2(h_turned[:, 1], h_turned[:, 0])
        q1, h1, l1 = self._standing(xy1, yaw1)
        translating, rotating = v != 0.0, turn != 0.0
        # level 0: the full move, 1: turn in place, 2: stay
        level = np.where(translating | rotating, 0, 2)
        heading, lateral = h1.copy(), l1.copy()
        self._set_pose(slice(None), q1)
        touched = np.zeros(self.n, dtype=bool)
        active = level < 2  # robots whose pose changed since the last test
        known = np.where(active, np.inf, self._clear)
        if not active.any():
            mujoco.mj_kinematics(m, d)
        while active.any():
            mujoco.mj_kinematics(m, d)
            clear, pairs = self.contacts.clearance(active)
            known[active] = np.inf
            known = np.minimum(known, clear)
            limit = np.where(level == 2, -np.inf, np.minimum(self._clear, 0.0))
            limit = np.where((level == 0) & translating, np.minimum(self._clear, SKIN), limit)
            refused = clear < limit - _TOL
            touched |= refused
            if len(pairs):
                a, b, dist = pairs
                touched[b[refused[a] & (dist < limit[a])]] = True
                touched[a[refused[b] & (dist < limit[b])]] = True
            level[refused] += 1
            level[refused & (level == 1) & ~rotating] = 2
            spin = np.flatnonzero(refused & (level == 1))
            if spin.size:
                q, heading[spin], lateral[spin] = self._standing(xy0[spin], yaw1[spin])
                self._set_pose(spin, q)
            stay = np.flatnonzero(refused & (level == 2))
            self._set_pose(stay, q0[stay])
            heading[stay], lateral[stay] = h0[stay], l0[stay]
            active = refused
        self._clear = known
        moved = level == 0
        self._xy = np.where(moved[:, None], xy1, xy0)
        self._yaw = np.where(level < 2, yaw1, yaw0)
        self._heading, self._lateral = heading, lateral
        achieved_omega = np.where(level < 2, omega, 0.0)
        dz = d.mocap_pos[self.mocap, 2] - q0[:, 2]
        self._account_energy(wheels, np.where(moved, v, 0.0), achieved_omega, dz, dt)
        return touched

    def poses(self) -> np.ndarray:
        """Every robot's mocap pose (n, 7): position m, then orientation quaternion w x y z."""
        d = self.data
        return np.concatenate([d.mocap_pos[self.mocap], d.mocap_quat[self.mocap]], axis=1)

    def _set_pose(self, robots: np.ndarray | slice, q: np.ndarray) -> None:
        """Put ``robots`` at the poses ``q`` (k, 7) as ``poses`` gives them."""
        ids = self.mocap[robots]
        self.data.mocap_pos[ids] = q[:, :3]
        # + 0.0: no negative zeros, so that xquat is bit for bit what a jointed robot's chassis
        # gets (its frame is composed with the identity, which turns -0.0 into 0.0)
        self.data.mocap_quat[ids] = q[:, 3:] + 0.0

    def _account_energy(
        self, wheels: np.ndarray, v: np.ndarray, omega: np.ndarray, dz: np.ndarray, dt: float
    ) -> None:
        """Add this tick's motor work (J): damping losses + |Δ kinetic| + |Δ potential|."""
        damping = (self._wheel_damping * wheels**2).sum(axis=1) * dt
        kinetic = 0.5 * (
            self._mass * v**2
            + self._yaw_inertia * omega**2
            + (self._wheel_inertia * wheels**2).sum(axis=1)
        )
        self.energy += damping + np.abs(kinetic - self._kinetic) + self._mass * GRAVITY * np.abs(dz)
        self._kinetic = kinetic

    # -- state -----------------------------------------------------------------------------
    def state(self) -> RobotState:
        """Poses read back from ``MjData`` (as ``MujocoBackend`` does); velocity is this tick's
        displacement over its duration; wheel speeds are the applied (scaled) commands."""
        d = self.data
        pos = d.xpos[self.body].copy()
        heading = d.xmat[self.body].reshape(-1, 3, 3)[:, :, 0].copy()
        yaw = np.arctan2(heading[:, 1], heading[:, 0])
        return RobotState(
            pos,
            yaw,
            heading,
            self._velocity.copy(),
            self._applied.copy(),
            self._tick_contact.copy(),
            d.xquat[self.body].copy(),
        )
