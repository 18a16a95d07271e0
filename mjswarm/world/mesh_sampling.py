"""Terrain meshes sampled into height grids: a mesh file (OBJ, STL, PLY, GLB, DAE; read with
trimesh, z up) is placed (``mjswarm.world.mesh_placement``) and rasterised straight down, the
highest surface at each grid sample, for ``Terrain.from_mesh`` (and the true-mesh checks of
``mjswarm.world.surface_tracking``).

Coordinates and heights in m. Every failure is a :class:`TerrainError` naming the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mjswarm.world.mesh_placement import MeshPlacement
from mjswarm.world.mesh_placement import place as place_mesh

MAX_CANDIDATES = 2_000_000  # (triangle, grid sample) pairs rasterised per chunk
EPS = 1e-9


class TerrainError(ValueError):
    """A terrain that cannot be built; the message names the mesh file and what is wrong."""


def placed_triangles(
    path: Path, placement: MeshPlacement, region: tuple[float, float, float, float]
) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (nv, 3) m, faces (nf, 3)) of the mesh file ``path`` after ``placement`` over
    ``region`` (``mjswarm.world.mesh_placement``). Raises :class:`TerrainError` if the file
    cannot be read, holds no triangles, has no extent in x or y, or keeps no triangle after
    placement."""
    vertices, faces = load_triangles(path)
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    if np.any(hi[:2] - lo[:2] <= EPS * np.maximum(1.0, np.abs(lo[:2]))):
        raise TerrainError(
            f"terrain mesh {str(path)!r} has no extent in x or y (bounds {lo} to {hi} m)"
        )
    vertices, faces = place_mesh(vertices, faces, placement, region)
    if len(faces) == 0:
        raise TerrainError(
            f"terrain mesh {str(path)!r}: no triangle is left after placement "
            f"({placement.describe()}); the mesh's own bounds are {bounds_text(lo, hi)}"
        )
    return vertices, faces


def covered_heights(
    path: Path,
    tris: np.ndarray,
    xs: np.ndarray,
    ys: np.ndarray,
    region: tuple[float, float, float, float],
    resolution: float,
    placement: MeshPlacement,
) -> np.ndarray:
    """Heights (len(ys), len(xs)) m of the placed triangles ``tris`` (nf, 3, 3) of ``path``
    at the grid samples (xs[j], ys[i]) m: the highest surface at each, and for a sample the
    mesh misses by at most one cell the mean of its covered neighbours. Raises
    :class:`TerrainError` naming a sample left uncovered further in (``region``, cell size
    ``resolution`` m and ``placement`` are named in the message)."""
    heights = fill_one_cell(rasterise_highest(tris, xs, ys))
    missing = ~np.isfinite(heights)
    if missing.any():
        i, j = np.argwhere(missing)[0]
        hint = (
            " (glTF files are y-up by convention: export the terrain with z up)"
            if path.suffix.lower() in (".glb", ".gltf")
            else ""
        )
        plo, phi = (
            tris.reshape(-1, 3).min(0),
            tris.reshape(-1, 3).max(0),
        )
        raise TerrainError(
            f"terrain mesh {str(path)!r} does not cover the region {tuple(region)}: "
            f"{int(missing.sum())} of {missing.size} grid samples are more than one cell "
            f"({resolution:g} m) from the surface, e.g. (x, y) = ({xs[j]:g}, {ys[i]:g}) m; "
            f"after placement ({placement.describe()}) the mesh spans "
            f"{bounds_text(plo, phi)}{hint}; try world.terrain.fit = 'region', offset or crop"
        )
    return heights


def fill_one_cell(heights: np.ndarray) -> np.ndarray:
    """``heights`` with each uncovered (−inf) sample that has a covered one among its eight
    neighbours set to the mean of those; the rest stay −inf."""
    covered = np.isfinite(heights)
    if covered.all():
        return heights
    pad_h = np.pad(np.where(covered, heights, 0.0), 1)
    pad_c = np.pad(covered.astype(float), 1)
    nrow, ncol = heights.shape
    total = np.zeros_like(heights)
    count = np.zeros_like(heights)
    for di in (0, 1, 2):
        for dj in (0, 1, 2):
            total += pad_h[di : di + nrow, dj : dj + ncol]
            count += pad_c[di : di + nrow, dj : dj + ncol]
    fill = ~covered & (count > 0)
    out = heights.copy()
    out[fill] = total[fill] / count[fill]
    return out


def load_triangles(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """(vertices (nv, 3) m, faces (nf, 3)) of a mesh file; a scene (GLB, DAE) is flattened
    with its node transforms applied."""
    import trimesh

    if path.suffix.lower() == ".dae":
        try:
            import collada  # noqa: F401  (trimesh reads COLLADA through pycollada)
        except ImportError:
            raise TerrainError(
                f"terrain mesh {str(path)!r}: reading COLLADA (.dae) needs the pycollada "
                "package (pip install pycollada), or export the mesh as OBJ, STL, PLY or GLB"
            ) from None
    try:
        loaded = trimesh.load(str(path))
    except Exception as exc:  # trimesh raises many kinds for unreadable files
        raise TerrainError(f"terrain mesh {str(path)!r} cannot be read: {exc}") from exc
    if isinstance(loaded, trimesh.Scene):
        meshes = [g for g in loaded.dump() if isinstance(g, trimesh.Trimesh)]
        loaded = trimesh.util.concatenate(meshes) if meshes else None
    if not isinstance(loaded, trimesh.Trimesh) or len(loaded.faces) == 0:
        raise TerrainError(f"terrain mesh {str(path)!r} is empty: it holds no triangles")
    return np.asarray(loaded.vertices, dtype=float), np.asarray(loaded.faces, dtype=np.int64)


def rasterise_highest(tris: np.ndarray, xs: np.ndarray, ys: np.ndarray) -> np.ndarray:
    """Highest z of the triangles ``tris`` (nf, 3, 3) straight above/below each grid sample
    (xs[j], ys[i]); −inf where no triangle covers a sample. Vectorised barycentric
    interpolation over (triangle, sample-in-its-bounding-box) pairs, in bounded chunks."""
    nrow, ncol = ys.size, xs.size
    dx, dy = xs[1] - xs[0], ys[1] - ys[0]
    a, e1, e2 = tris[:, 0], tris[:, 1] - tris[:, 0], tris[:, 2] - tris[:, 0]
    area2 = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]  # twice the signed projected area
    scale = np.abs(e1[:, :2]).max(axis=1) * np.abs(e2[:, :2]).max(axis=1)
    lo, hi = tris[:, :, :2].min(axis=1), tris[:, :, :2].max(axis=1)
    j0 = np.clip(np.ceil((lo[:, 0] - xs[0]) / dx - 1e-9), 0, ncol).astype(np.int64)
    j1 = np.clip(np.floor((hi[:, 0] - xs[0]) / dx + 1e-9), -1, ncol - 1).astype(np.int64)
    i0 = np.clip(np.ceil((lo[:, 1] - ys[0]) / dy - 1e-9), 0, nrow).astype(np.int64)
    i1 = np.clip(np.floor((hi[:, 1] - ys[0]) / dy + 1e-9), -1, nrow - 1).astype(np.int64)
    nj, ni = np.maximum(j1 - j0 + 1, 0), np.maximum(i1 - i0 + 1, 0)
    vertical = np.abs(area2) <= EPS * scale  # no area seen from above
    keep = np.flatnonzero(~vertical & (nj > 0) & (ni > 0))
    best = np.full(nrow * ncol, -np.inf)
    done = np.cumsum(ni[keep] * nj[keep])
    cuts = np.searchsorted(
        done, np.arange(MAX_CANDIDATES, done[-1] if done.size else 0, MAX_CANDIDATES)
    )
    for chunk in np.split(keep, np.unique(cuts)):
        count = ni[chunk] * nj[chunk]
        t = np.repeat(chunk, count)
        k = np.arange(t.size) - np.repeat(np.cumsum(count) - count, count)
        jj, ii = j0[t] + k % nj[t], i0[t] + k // nj[t]
        px, py = xs[jj] - a[t, 0], ys[ii] - a[t, 1]
        l1 = (px * e2[t, 1] - py * e2[t, 0]) / area2[t]
        l2 = (e1[t, 0] * py - e1[t, 1] * px) / area2[t]
        inside = (l1 >= -1e-9) & (l2 >= -1e-9) & (l1 + l2 <= 1 + 1e-9)
        z = a[t, 2] + l1 * e1[t, 2] + l2 * e2[t, 2]
        np.maximum.at(best, (ii * ncol + jj)[inside], z[inside])
    return best.reshape(nrow, ncol)


def bounds_text(lo: np.ndarray, hi: np.ndarray) -> str:
    """``x a..b, y c..d, z e..f m`` for messages."""
    return ", ".join(f"{k} {a:.6g}..{b:.6g}" for k, a, b in zip("xyz", lo, hi, strict=False)) + " m"
