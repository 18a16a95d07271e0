"""What a rendered view draws into MuJoCo's scene besides the model (video frames).

- **Robots**: each chassis coloured by its state (free, manager, worker, faulty). Seen from
  afar a robot (0.45 m) is a few pixels, so a state-coloured sphere with a dark base is drawn
  over it whose size is fixed *on screen* (``MARKER_PX`` pixels, from the camera's footprint at
  the robot); in close-ups, where the chassis itself is larger, no marker hides it.
- **Sensor ranges**: the primary sensor's range (PSR) as a ring lying on the terrain (its
  height sampled at each of ``RING_SEGMENTS`` points), coloured by primary type: a line that
  hills cannot cut, and rings of neighbours stay apart instead of merging into one blob.
- **Task sources** coloured by state (waiting, open, executing), also screen-sized.
- **Communication links** of this tick, as thin screen-sized capsules.
- **Light**: the model's sun straight down shows no relief; the scene's lights are turned to a
  low sun from the south-west with a weak headlight, so slopes shade.

:func:`project` maps world points to pixels for the same camera (the HUD's robot ids).
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from mjswarm.record.run_log import STATE_RGBA, TASK_RGBA, task_sources
from mjswarm.robot import CHASSIS_RADIUS, ROLE_RGBA

MARKER_PX = 9.0  # robot marker radius on screen, px
TASK_PX = 6.0  # task-source marker radius on screen, px
RING_PX = 1.3  # sensor-ring half-thickness on screen, px
LINK_PX = 1.0  # communication-link half-thickness on screen, px
RING_SEGMENTS = 64
RING_ALPHA = 0.85
GROUND_RGBA = (0.56, 0.62, 0.45, 1.0)  # the terrain in renders: lighter than the model's
BASE_RGBA = (0.08, 0.08, 0.08, 1.0)  # the dark base under a robot marker (contrast on any ground)
LINK_RGBA = (0.45, 0.75, 1.0, 0.8)
SUN_DIR = np.array([0.55, 0.4, -0.73]) / np.linalg.norm([0.55, 0.4, -0.73])  # from the south-west


def screen_scale(scn: Any, points: np.ndarray, fovy_deg: float, height_px: int) -> np.ndarray:
    """Metres per pixel at world ``points`` (k, 3) for the scene's camera (perspective: the
    view-axis depth × 2 tan(fovy/2) / image height)."""
    cam = scn.camera[0]
    depth = (np.asarray(points, dtype=float) - np.asarray(cam.pos)) @ np.asarray(cam.forward)
    depth = np.maximum(depth, 1e-3)
    return depth * 2.0 * math.tan(math.radians(fovy_deg) / 2.0) / height_px


def project(
    scn: Any, points: np.ndarray, fovy_deg: float, size: tuple[int, int]
) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (k, 2) (x right, y down) of world ``points`` (k, 3) m in a
    ``size = (width, height)`` image of the scene's camera, and whether each is in front of it."""
    w, h = size
    cam = scn.camera[0]
    fwd, up = np.asarray(cam.forward, dtype=float), np.asarray(cam.up, dtype=float)
    right = np.cross(fwd, up)
    v = np.asarray(points, dtype=float) - np.asarray(cam.pos, dtype=float)
    z = v @ fwd
    t = math.tan(math.radians(fovy_deg) / 2.0)
    zs = np.where(z > 1e-6, z, 1e-6)
    px = w / 2.0 + (v @ right) / (zs * t) * (h / 2.0)
    py = h / 2.0 - (v @ up) / (zs * t) * (h / 2.0)
    return np.column_stack([px, py]), z > 1e-6


def light_for_relief(scn: Any) -> None:
    """A low sun from the south-west and a weak headlight, so the terrain's slopes shade."""
    for k in range(scn.nlight):
        light = scn.lights[k]
        if light.headlight:
            light.ambient[:] = (0.28, 0.28, 0.28)
            light.diffuse[:] = (0.22, 0.22, 0.22)
        else:
            light.dir[:] = SUN_DIR
            light.ambient[:] = (0.05, 0.05, 0.05)
            light.diffuse[:] = (0.62, 0.60, 0.56)
        light.specular[:] = (0.05, 0.05, 0.05)


class Overlays:
    """Adds the overlays of one simulation to a scene (see the module docstring)."""

    def __init__(self, sim: Any, size: tuple[int, int]) -> None:
        import mujoco

        self._mj = mujoco
        m = sim.model
        self.size = size
        self.fovy = float(m.vis.global_.fovy)
        self._chassis = {int(g): i for i, g in enumerate(sim.backend.chassis_geom)}
        hfield = int(mujoco.mjtGeom.mjGEOM_HFIELD)
        self._ground = {g for g in range(m.ngeom) if int(m.geom_type[g]) == hfield}
        self._psr = float(sim.scenario.sensors.psr)
        self.ring_rgba = [
            (*ROLE_RGBA[r.primary_type % len(ROLE_RGBA)][:3], RING_ALPHA) for r in sim.world.robots
        ]
        a = np.linspace(0.0, 2.0 * math.pi, RING_SEGMENTS + 1)
        self._circle = np.column_stack([np.cos(a), np.sin(a)])
        self._terrain = sim.world.terrain
        self.marker_radius = np.zeros(sim.n)  # m, this frame's robot marker radii (0: none)
        self.marker_center = np.zeros((sim.n, 3))  # m, this frame's marker centres

    def add(self, sim: Any, scn: Any, states: list[str]) -> None:
        """Recolour chassis and ground, light the scene, and add every overlay geom."""
        mj = self._mj
        obj_geom = int(mj.mjtObj.mjOBJ_GEOM)
        for g in range(scn.ngeom):
            geom = scn.geoms[g]
            if geom.objtype != obj_geom:
                continue
            if geom.objid in self._chassis:
                geom.rgba[:] = STATE_RGBA[states[self._chassis[geom.objid]]]
                geom.specular = 0.0
            elif geom.objid in self._ground:
                geom.rgba[:] = GROUND_RGBA
        light_for_relief(scn)
        pos = np.array(sim.data.xpos[sim.backend.body])
        h = self.size[1]
        scale = screen_scale(scn, pos, self.fovy, h)
        eye = np.eye(3).ravel()
        sphere, cyl = mj.mjtGeom.mjGEOM_SPHERE, mj.mjtGeom.mjGEOM_CYLINDER
        for i in range(sim.n):
            self._ring(scn, pos[i], max(0.04, RING_PX * scale[i]), self.ring_rgba[i])
        for a, b in getattr(sim, "comm_links", None) or ():
            r = max(0.03, LINK_PX * float(np.mean(scale[[a, b]])))
            self._capsule(scn, pos[a] + (0, 0, 0.5), pos[b] + (0, 0, 0.5), r, LINK_RGBA)
        for i in range(sim.n):
            r = MARKER_PX * scale[i]
            center = pos[i] + (0.0, 0.0, 0.35 + r)
            self.marker_center[i] = center
            if r <= 1.2 * CHASSIS_RADIUS:  # a close-up: the chassis itself shows
                self.marker_radius[i] = 0.0
                self.marker_center[i] = pos[i]
                continue
            self.marker_radius[i] = r
            self._geom(scn, cyl, (1.3 * r, 0.02 * r, 0.0), center - (0, 0, 0.9 * r), eye, BASE_RGBA)
            self._geom(scn, sphere, (r, r, r), center, eye, STATE_RGBA[states[i]])
        for src, state in task_sources(sim):
            p = np.asarray(src.position, dtype=float)
            r = max(0.5, TASK_PX * float(screen_scale(scn, p[None], self.fovy, h)[0]))
            self._geom(scn, cyl, (r, 0.4 * r, 0.0), p + (0, 0, 0.4 * r), eye, TASK_RGBA[state])

    def _ring(self, scn: Any, center: np.ndarray, half_width: float, rgba) -> None:
        """PSR ring around ``center`` as flat boxes lying on the terrain (a box is 12 triangles:
        rings of capsules cost ~4x the whole scene on a CPU renderer)."""
        xy = center[:2] + self._psr * self._circle
        z = np.asarray(self._terrain.height(xy[:, 0], xy[:, 1])) + 0.05 + half_width
        pts = np.column_stack([xy, z])
        d = np.diff(pts, axis=0)
        length = np.linalg.norm(d, axis=1)
        ax = d / length[:, None]
        ay = np.column_stack([-ax[:, 1], ax[:, 0], np.zeros(len(ax))])
        ay /= np.linalg.norm(ay, axis=1)[:, None]
        az = np.cross(ax, ay)
        mats = np.stack([ax, ay, az], axis=2).reshape(len(ax), 9)  # columns: the box's axes
        mid = 0.5 * (pts[:-1] + pts[1:])
        box = self._mj.mjtGeom.mjGEOM_BOX
        for k in range(len(mid)):
            size = (0.5 * length[k] + half_width, half_width, 0.3 * half_width)
            self._geom(scn, box, size, mid[k], mats[k], rgba)

    def _capsule(self, scn: Any, p0, p1, radius: float, rgba) -> None:
        if scn.ngeom >= scn.maxgeom:
            return
        mj = self._mj
        g = scn.geoms[scn.ngeom]
        mj.mjv_initGeom(
            g, mj.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), np.eye(3).ravel(),
            np.asarray(rgba, dtype=np.float32),
        )  # fmt: skip
        mj.mjv_connector(
            g, mj.mjtGeom.mjGEOM_CAPSULE, radius, np.asarray(p0, float), np.asarray(p1, float)
        )
        g.specular = 0.0
        scn.ngeom += 1

    def _geom(self, scn: Any, kind, size, pos, mat, rgba) -> None:
        if scn.ngeom >= scn.maxgeom:
            return
        geom = scn.geoms[scn.ngeom]
        self._mj.mjv_initGeom(
            geom,
            kind,
            np.asarray(size, dtype=float),
            np.asarray(pos, dtype=float),
            mat,
            np.asarray(rgba, dtype=np.float32),
        )
        geom.specular = 0.0  # keep the state colour readable under bright light
        scn.ngeom += 1
