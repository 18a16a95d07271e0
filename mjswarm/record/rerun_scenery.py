"""The static scenery of a Rerun recording (metres, world frame, z up): ``world/terrain``
(Mesh3D of the height grid, coloured by height), ``world/obstacles/boxes`` and
``world/obstacles/cylinders`` (the compiled geoms), ``world/region``, ``world/banned``, and
``world/robots/<id>/primary_range`` (the primary-sensor range, a child of the robot's pose)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import mujoco
import numpy as np
import rerun as rr

from mjswarm.robot import ROLE_RGBA

if TYPE_CHECKING:
    from mjswarm.sim import Simulation

RING_POINTS = 49


def rgba8(rgba: tuple[float, ...]) -> tuple[int, ...]:
    """Colour 0-1 → 0-255."""
    return tuple(int(round(255 * c)) for c in rgba)


def xyzw(wxyz: np.ndarray) -> np.ndarray:
    """MuJoCo (w, x, y, z) quaternions (..., 4) → Rerun (x, y, z, w)."""
    return np.asarray(wxyz)[..., [1, 2, 3, 0]]


def log_scenery(rec: rr.RecordingStream, sim: Simulation) -> None:
    """Log the static scenery: terrain mesh, obstacles, region outline, banned regions, the
    primary-sensor range rings (children of each robot's pose) and the styles of the
    per-tick batches."""
    terrain = sim.world.terrain
    h = terrain.heights
    nrow, ncol = h.shape
    x0, y0, x1, y1 = terrain.region
    gx, gy = np.meshgrid(np.linspace(x0, x1, ncol), np.linspace(y0, y1, nrow))
    verts = np.column_stack([gx.ravel(), gy.ravel(), h.ravel()])
    idx = np.arange(nrow * ncol).reshape(nrow, ncol)
    a, b, c, d = (
        idx[:-1, :-1].ravel(),
        idx[:-1, 1:].ravel(),
        idx[1:, :-1].ravel(),
        idx[1:, 1:].ravel(),
    )
    tris = np.concatenate([np.column_stack([a, b, d]), np.column_stack([a, d, c])])
    dzdy, dzdx = np.gradient(h, terrain.dy, terrain.dx)
    normals = np.column_stack([-dzdx.ravel(), -dzdy.ravel(), np.ones(h.size)])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    span = terrain.zmax - terrain.zmin
    s = (h.ravel() - terrain.zmin) / span if span > 0 else np.zeros(h.size)
    low, high = np.array([0.42, 0.50, 0.32]), np.array([0.60, 0.52, 0.40])
    colors = np.clip((low + s[:, None] * (high - low)) * 255, 0, 255).astype(np.uint8)
    rec.log(
        "world/terrain",
        rr.Mesh3D(
            vertex_positions=verts,
            triangle_indices=tris,
            vertex_normals=normals,
            vertex_colors=colors,
        ),
        static=True,
    )
    _log_obstacles(rec, sim)
    rx0, ry0, rx1, ry1 = sim.world.region
    z = terrain.zmin + 0.05
    outline = [[rx0, ry0, z], [rx1, ry0, z], [rx1, ry1, z], [rx0, ry1, z], [rx0, ry0, z]]
    rec.log(
        "world/region",
        rr.LineStrips3D([outline], colors=[(255, 255, 255)], radii=0.1),
        static=True,
    )
    banned = sim.scenario.world.banned
    if banned:
        rec.log(
            "world/banned",
            rr.Boxes3D(
                mins=[(b.rect[0], b.rect[1], terrain.zmin) for b in banned],
                sizes=[(b.rect[2] - b.rect[0], b.rect[3] - b.rect[1], span + 0.3) for b in banned],
                labels=[f"banned {b.start:g}–{b.stop:g} s" for b in banned],
                colors=[(220, 40, 40, 80)],
                fill_mode="solid",
            ),
            static=True,
        )
    ang = np.linspace(0.0, 2 * np.pi, RING_POINTS)
    psr = sim.scenario.sensors.psr
    ring = np.column_stack([psr * np.cos(ang), psr * np.sin(ang), np.zeros_like(ang)])
    for i, spec in enumerate(sim.world.robots):
        col = rgba8(ROLE_RGBA[spec.primary_type % len(ROLE_RGBA)])
        rec.log(
            f"world/robots/{i}/primary_range",
            rr.LineStrips3D([ring], colors=[col], radii=0.03),
            static=True,
        )
    rec.log(
        "world/obstacle_hits",
        rr.Points3D.from_fields(colors=[(255, 60, 60)], radii=0.06),
        static=True,
    )
    rec.log(
        "world/comm_links",
        rr.LineStrips3D.from_fields(colors=[(120, 200, 255)], radii=0.04),
        static=True,
    )


def _log_obstacles(rec: rr.RecordingStream, sim: Simulation) -> None:
    m = sim.model
    boxes, cyls = [], []
    for k in range(len(sim.world.obstacles)):
        try:
            g = m.geom(f"obstacle_{k}").id
        except KeyError:
            continue
        quat = np.zeros(4)
        mujoco.mju_mat2Quat(
            quat, sim.data.geom_xmat[g]
        )  # world pose: obstacles sit in static bodies
        row = (sim.data.geom_xpos[g].copy(), m.geom_size[g].copy(), xyzw(quat))
        (boxes if int(m.geom_type[g]) == mujoco.mjtGeom.mjGEOM_BOX else cyls).append(row)
    col = (140, 115, 90)
    if boxes:
        rec.log(
            "world/obstacles/boxes",
            rr.Boxes3D(
                centers=[b[0] for b in boxes],
                half_sizes=[b[1] for b in boxes],
                quaternions=[rr.Quaternion(xyzw=b[2]) for b in boxes],
                colors=[col],
                fill_mode="solid",
            ),
            static=True,
        )
    if cyls:
        rec.log(
            "world/obstacles/cylinders",
            rr.Cylinders3D(
                centers=[c[0] for c in cyls],
                radii=[c[1][0] for c in cyls],
                lengths=[2 * c[1][1] for c in cyls],
                colors=[col],
                fill_mode="solid",
            ),
            static=True,
        )
