"""Chassis overlap distances for the kinematic backend, as MuJoCo's ``mj_collision`` gives them.

The kinematic robots are jointless mocap bodies (``mjswarm.robot``), and MuJoCo makes no
contacts between two bodies without degrees of freedom, so ``mj_collision`` cannot test them.
``ChassisContacts`` finds the same distances itself:

- **broad phase**: a chassis is a candidate against an obstacle or wall geom whose world AABB
  lies within the chassis' bounding sphere plus the margin (the obstacles are static: their
  AABBs are binned once on a plan-view grid), and against another chassis whose centre is
  within two bounding radii plus the margin (a k-d tree per test). Both are conservative:
  every pair ``mj_collision`` would report is a candidate.
- **narrow phase**: MuJoCo's own collision functions, with the pair's margin as
  ``mj_collision`` sets it (the larger geom margin). Box against box is ``mj_geomDistance``
  with the native CCD flag off, which then calls ``mjc_BoxBox`` exactly as ``mj_collision``
  does; any other pair (a box against a cylinder goes through ``mjc_Convex``, which
  ``mj_geomDistance`` replaces by a distance query) is ``mj_collision`` on a two-geom *probe*
  model whose geoms take the pair's sizes and poses. Both find the pairs ``mj_collision``
  finds on a model with jointed robots (with the chassis margin in ``body_margin`` too) and
  their distances, to the last bit but for deep box-box overlaps (within 1e-12 m:
  tests/test_chassis_contacts.py).

Distances in m; negative is overlap.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np
from scipy.spatial import cKDTree

from mjswarm.world.groups import BIT_CHASSIS, BIT_OBSTACLE, GROUP_OBSTACLE

CELL = 2.0  # m, side of the plan-view cells the obstacles are binned on
_EPS = 1e-6  # m, slack on the conservative broad-phase tests
_BOX = int(mujoco.mjtGeom.mjGEOM_BOX)


class ChassisContacts:
    """Overlap distances between the chassis geoms ``chassis`` (n,) of a compiled model and
    every obstacle geom (``GROUP_OBSTACLE`` geoms a chassis collides with) or other chassis,
    at the poses in ``data`` (after ``mj_kinematics``), with every chassis' margin
    ``geom_margin``. Turns native CCD off in ``model`` (its box-box distances need it; nothing
    else of the kinematic backend's model collides)."""

    def __init__(self, model: mujoco.MjModel, data: mujoco.MjData, chassis: np.ndarray) -> None:
        self.model, self.data = model, data
        self.chassis = np.asarray(chassis, dtype=int)
        m = model
        collides = ((m.geom_contype & (BIT_CHASSIS | BIT_OBSTACLE)) != 0) | (
            (m.geom_conaffinity & BIT_CHASSIS) != 0
        )
        self.obstacles = np.flatnonzero((m.geom_group == GROUP_OBSTACLE) & collides)
        types = set(m.geom_type[self.obstacles].tolist()) | set(m.geom_type[self.chassis].tolist())
        other = types - {int(t) for t in _PROBE_TYPES}
        if other:
            names = ", ".join(sorted(mujoco.mjtGeom(t).name for t in other))
            raise ValueError(f"chassis contacts are measured on boxes and cylinders, not {names}")
        self._ccd_flags = m.opt.disableflags
        m.opt.disableflags = self._ccd_flags | int(mujoco.mjtDisableBit.mjDSBL_NATIVECCD)
        self._rb = float(m.geom_rbound[self.chassis].max(initial=0.0))
        self._margin = float(m.geom_margin[self.chassis].max(initial=0.0))
        self._bin_obstacles()
        # pairs other than box-box go through the probe model
        needs_probe = types != {_BOX} and len(self.chassis) > 0
        self._probe = _Probe(m, self._ccd_flags) if needs_probe else None

    # -- broad phase ------------------------------------------------------------------------
    def _bin_obstacles(self) -> None:
        """World AABBs (centre, half extents) of the static obstacle geoms, binned on a grid of
        CELL m cells by their plan-view extent grown by a chassis' reach."""
        m, d, g = self.model, self.data, self.obstacles
        local_c, local_e = m.geom_aabb[g, :3], m.geom_aabb[g, 3:]
        rot = d.geom_xmat[g].reshape(-1, 3, 3)
        self._box_c = d.geom_xpos[g] + np.einsum("kij,kj->ki", rot, local_c)
        self._box_e = np.einsum("kij,kj->ki", np.abs(rot), local_e)
        self._reach = self._rb + self._margin + _EPS
        lo = self._box_c[:, :2] - self._box_e[:, :2] - self._reach
        hi = self._box_c[:, :2] + self._box_e[:, :2] + self._reach
        self._origin = lo.min(axis=0) if len(g) else np.zeros(2)
        top = hi.max(axis=0) if len(g) else np.zeros(2)
        self._shape = np.maximum(np.ceil((top - self._origin) / CELL).astype(int), 1)
        c0 = np.floor((lo - self._origin) / CELL).astype(int)
        c1 = np.minimum(np.floor((hi - self._origin) / CELL).astype(int), self._shape - 1)
        cells, owners = [], []
        for k in range(len(g)):
            xs, ys = np.arange(c0[k, 0], c1[k, 0] + 1), np.arange(c0[k, 1], c1[k, 1] + 1)
            cells.append((ys[:, None] * self._shape[0] + xs[None, :]).ravel())
            owners.append(np.full(cells[-1].size, k))
        cell = np.concatenate(cells) if cells else np.zeros(0, int)
        owner = np.concatenate(owners) if owners else np.zeros(0, int)
        order = np.argsort(cell, kind="stable")
        self._cell_geoms = owner[order]
        counts = np.bincount(cell, minlength=int(self._shape.prod()))
        self._cell_start = np.concatenate([[0], np.cumsum(counts)[:-1]])
        self._cell_count = counts

    def _obstacle_candidates(self, robots: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(robot, obstacle index) pairs whose chassis sphere reaches the obstacle's AABB."""
        p = self.data.geom_xpos[self.chassis[robots]]
        c = np.floor((p[:, :2] - self._origin) / CELL).astype(int)
        inside = ((c >= 0) & (c < self._shape)).all(axis=1)
        robots, p, c = robots[inside], p[inside], c[inside]
        cell = c[:, 1] * self._shape[0] + c[:, 0]
        count = self._cell_count[cell]
        total = int(count.sum())
        if not total:
            return np.zeros(0, int), np.zeros(0, int)
        first = np.repeat(self._cell_start[cell] - (np.cumsum(count) - count), count)
        k = self._cell_geoms[first + np.arange(total)]
        r = np.repeat(np.arange(len(robots)), count)
        gap = np.maximum(np.abs(p[r] - self._box_c[k]) - self._box_e[k], 0.0)
        near = np.einsum("ij,ij->i", gap, gap) <= self._reach * self._reach
        return robots[r[near]], k[near]

    def _chassis_candidates(self, active: np.ndarray) -> np.ndarray:
        """(i, j) chassis pairs, i < j, at least one of them active, whose centres are within
        two bounding radii plus the margin."""
        if len(self.chassis) < 2:
            return np.zeros((0, 2), int)
        tree = cKDTree(self.data.geom_xpos[self.chassis])
        pairs = tree.query_pairs(2.0 * self._rb + self._margin + _EPS, output_type="ndarray")
        return pairs[active[pairs[:, 0]] | active[pairs[:, 1]]]

    # -- narrow phase -----------------------------------------------------------------------
    def _distance(self, g1: int, g2: int) -> float:
        """MuJoCo's smallest contact distance (m) of geoms ``g1``, ``g2`` under the pair's
        margin, inf when they are farther apart than it."""
        m = self.model
        margin = max(float(m.geom_margin[g1]), float(m.geom_margin[g2]))
        if m.geom_type[g1] == _BOX and m.geom_type[g2] == _BOX:
            dist = mujoco.mj_geomDistance(m, self.data, g1, g2, margin, None)
            return dist if dist < margin else math.inf
        return self._probe.distance(self.data, g1, g2, margin)

    def clearance(self, active: np.ndarray) -> tuple[np.ndarray, tuple]:
        """Clearance (n,) m of every chassis (inf beyond the margin; negative: overlap) from its
        contacts with obstacles (``active`` (n,) bool chassis only) and with other chassis
        (pairs with an active one), and the chassis-chassis contacts ``(a, b, distance)``."""
        n = len(self.chassis)
        clear = np.full(n, np.inf)
        robots, k = self._obstacle_candidates(np.flatnonzero(active))
        geoms = self.obstacles[k]
        for r, g in zip(robots.tolist(), geoms.tolist(), strict=True):
            dist = self._distance(int(self.chassis[r]), g)
            if dist < clear[r]:
                clear[r] = dist
        pairs = self._chassis_candidates(active)
        if not len(pairs):
            return clear, ()
        dist = np.array(
            [self._distance(int(self.chassis[i]), int(self.chassis[j])) for i, j in pairs.tolist()]
        )
        hit = np.isfinite(dist)
        if not hit.any():
            return clear, ()
        a, b, dist = pairs[hit, 0], pairs[hit, 1], dist[hit]
        np.minimum.at(clear, a, dist)
        np.minimum.at(clear, b, dist)
        return clear, (a, b, dist)


class _Probe:
    """A two-geom model (a static slot and a slot on a free body) on which ``mj_collision``
    measures one pair of the world's geoms: each slot takes its geom's type-specific data
    (size, bounding radius and box, margin, gap) and world pose, then the contacts' smallest
    distance is MuJoCo's for that pair. ``flags`` are the world's own disable flags (native
    CCD as the world has it)."""

    def __init__(self, world: mujoco.MjModel, flags: int) -> None:
        kinds = sorted(set(world.geom_type.tolist()) & {int(t) for t in _PROBE_TYPES})
        self._slot: dict[int, tuple[int, int]] = {}
        spec = mujoco.MjSpec()
        body = spec.worldbody.add_body(name="free")
        body.add_freejoint()
        for t in kinds:
            for parent, side in ((spec.worldbody, "static"), (body, "free")):
                geom = parent.add_geom(name=f"{side}{t}", type=mujoco.mjtGeom(t), size=[1, 1, 1])
                geom.contype, geom.conaffinity = 1, 1
        self.model = spec.compile()  # the compiler numbers the world's geoms first
        for t in kinds:
            self._slot[t] = (self.model.geom(f"static{t}").id, self.model.geom(f"free{t}").id)
        self.model.opt.disableflags = flags
        for field in ("ccd_iterations", "ccd_tolerance"):
            setattr(self.model.opt, field, getattr(world.opt, field))
        self.data = mujoco.MjData(self.model)
        self._world = world

    def distance(self, data: mujoco.MjData, g1: int, g2: int, margin: float) -> float:
        """The world geoms ``g1``, ``g2``'s smallest contact distance (m) at ``data``'s poses,
        inf beyond ``margin``."""
        w, p, pd = self._world, self.model, self.data
        t1, t2 = int(w.geom_type[g1]), int(w.geom_type[g2])
        s1 = self._slot[t1][0]
        s2 = self._slot[t2][1]
        p.geom_conaffinity[:] = 0
        p.geom_contype[:] = 0
        for s, g in ((s1, g1), (s2, g2)):
            p.geom_size[s] = w.geom_size[g]
            p.geom_rbound[s] = w.geom_rbound[g]
            p.geom_aabb[s] = w.geom_aabb[g]
            p.geom_margin[s] = w.geom_margin[g]
            p.geom_gap[s] = w.geom_gap[g]
            p.geom_contype[s] = p.geom_conaffinity[s] = 1
            pd.geom_xpos[s] = data.geom_xpos[g]
            pd.geom_xmat[s] = data.geom_xmat[g]
        mujoco.mj_collision(p, pd)
        if not pd.ncon:
            return math.inf
        dist = float(pd.contact.dist[: pd.ncon].min())
        return dist if dist < margin else math.inf


_PROBE_TYPES = (mujoco.mjtGeom.mjGEOM_BOX, mujoco.mjtGeom.mjGEOM_CYLINDER)
