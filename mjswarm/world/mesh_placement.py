"""Placing a terrain mesh (a DEM in its own coordinates) in the world region.

A mesh exported from a GIS or a modelling tool is rarely in the region's coordinates: it may be
centred on its origin, in UTM metres or in print units. The placement keys of
``world.terrain`` (crop, scale, fit, z_scale, offset) move it onto the region with no script;
:func:`place` applies them to the vertex array, in that order (see ``TerrainConfig``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class MeshPlacement:
    """How a mesh is put into the world: ``crop`` (x0, y0, x1, y1) in mesh units or None,
    ``scale`` (x, y, z factor), ``fit`` ``"none"`` or ``"region"``, ``z_scale`` (height factor),
    ``offset`` (dx, dy, dz) m added last."""

    fit: str = "none"
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    scale: float = 1.0
    z_scale: float = 1.0
    crop: tuple[float, float, float, float] | None = None

    @property
    def identity(self) -> bool:
        """True when the mesh keeps its own coordinates."""
        return self == MeshPlacement()

    def describe(self) -> str:
        """The non-default keys, e.g. ``fit='region', z_scale=2.5``, for messages."""
        parts = [
            f"{name}={value!r}"
            for name, value, default in (
                ("crop", self.crop, None),
                ("scale", self.scale, 1.0),
                ("fit", self.fit, "none"),
                ("z_scale", self.z_scale, 1.0),
                ("offset", self.offset, (0.0, 0.0, 0.0)),
            )
            if value != default
        ]
        return ", ".join(parts) if parts else "none (mesh coordinates kept)"


def place(
    vertices: np.ndarray,
    faces: np.ndarray,
    placement: MeshPlacement,
    region: tuple[float, float, float, float],
) -> tuple[np.ndarray, np.ndarray]:
    """The mesh ``vertices`` (nv, 3), ``faces`` (nf, 3) moved by ``placement`` into world
    coordinates (m) for ``region`` (xmin, ymin, xmax, ymax). ``crop`` keeps the faces with a
    vertex over the crop rectangle, and ``fit = "region"`` maps that rectangle (or the mesh's
    x/y bounds) onto the region: one factor k = max(region width / extent width, region height
    / extent height) on x, y and z (slopes are kept) so the extent covers the region, its centre
    on the region's centre."""
    v = np.array(vertices, dtype=float)
    f = np.asarray(faces)
    if placement.crop is not None:
        x0, y0, x1, y1 = placement.crop
        inside = (v[:, 0] >= x0) & (v[:, 0] <= x1) & (v[:, 1] >= y0) & (v[:, 1] <= y1)
        f = f[inside[f].any(axis=1)]
        lo, hi = np.array([x0, y0]), np.array([x1, y1])
    else:
        lo, hi = v[:, :2].min(axis=0), v[:, :2].max(axis=0)
    if placement.fit == "region":
        width = np.array([region[2] - region[0], region[3] - region[1]])
        k = float(np.max(width / (hi - lo)))
        centre = 0.5 * (lo + hi)
        v *= k
        v[:, :2] += 0.5 * np.array([region[0] + region[2], region[1] + region[3]]) - k * centre
    else:
        v *= placement.scale
    v[:, 2] *= placement.z_scale
    v += np.asarray(placement.offset, dtype=float)
    return v, f
