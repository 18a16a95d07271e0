"""Ray casts against the obstacle model's boxes and vertical cylinders, compiled by numba.

The obstacle sensor's fans (``mj_multiRay``) and the line-of-sight segments (``mj_ray``) were
one MuJoCo call per robot or segment, with the per-call and per-geom costs of MuJoCo's generic
loops (~11 µs per 32-ray fan on a 10 m tile, BENCHMARKS.md). Every obstacle is a union of
boxes and vertical cylinders (``mjswarm.world.obstacles``), so one compiled loop over the whole
swarm casts them all. The arithmetic is MuJoCo's own, operation for operation (its C functions
``ray_map``, ``ray_quad``, ``ray_sphere``, ``ray_box``, ``ray_cylinder``, and ``mj_multiRay``'s
cut-off elimination ``mju_dist3(geom, pnt) > cutoff + rbound``), with no fused multiply-add
(numba emits none without ``fastmath``): the distances are MuJoCo's bit for bit, which
tests/test_ray_kernels.py checks against ``mj_multiRay`` and ``mj_ray`` on random poses.
MuJoCo's bounding-angle and body culling only skip geoms a ray cannot hit, so they are left
out.

Geoms are given as columns: ``kind`` (g,) int (``BOX``, ``CYLINDER``: MuJoCo's geom types),
``pos`` (g, 3) m, ``mat`` (g, 9) row-major rotation, ``size`` (g, 3) m (MuJoCo's geom_size),
``rbound`` (g,) m. Each query names a row of a candidate table (``ptr`` (rows + 1,),
``cand`` (ptr[-1],) geom ids ascending: MuJoCo's loop order, so ties go to the same geom).
"""

from __future__ import annotations

import math

import numba
import numpy as np

BOX = 6  # mujoco.mjtGeom.mjGEOM_BOX
CYLINDER = 5  # mujoco.mjtGeom.mjGEOM_CYLINDER
MINVAL = 1e-15  # mjMINVAL

_jit = numba.njit(cache=True, nogil=True)
_inline = numba.njit(cache=True, nogil=True, inline="always")


@_inline
def _quad(a: float, b: float, c: float) -> float:
    """Smallest non-negative root of a·x² + 2·b·x + c = 0, or −1 (``ray_quad``)."""
    det = b * b - a * c
    if det < 0 or a < MINVAL:
        return -1.0
    det = math.sqrt(det)
    x0 = (-b - det) / a
    x1 = (-b + det) / a
    if x0 >= 0:
        return x0
    if x1 >= 0:
        return x1
    return -1.0


@_inline
def _face(x: float, sol: float, p0: float, p1: float, h0: float, h1: float) -> float:
    """``x`` updated with a box face hit at ``sol`` where the hit's two in-face coordinates
    (p0, p1) lie within the face's half sizes (h0, h1) (``ray_box``'s inner test)."""
    if sol >= 0 and abs(p0) <= h0 and abs(p1) <= h1 and (x < 0 or sol < x):
        return sol
    return x


@_inline
def _local_hit(
    kind: int,
    g: int,
    mat: np.ndarray,
    size: np.ndarray,
    lp0: float,
    lp1: float,
    lp2: float,
    vx: float,
    vy: float,
    vz: float,
) -> float:
    """Distance to box or cylinder ``g`` of a ray that passed its bounding sphere, from the
    point (lp0, lp1, lp2) m in the geom's frame (``ray_map``'s lpnt) along the world vector
    (vx, vy, vz): ``ray_box`` / ``ray_cylinder`` after their sphere test, or −1."""
    s0, s1, s2 = size[g, 0], size[g, 1], size[g, 2]
    lv0 = mat[g, 0] * vx + mat[g, 3] * vy + mat[g, 6] * vz  # lvec = mat' · vec
    lv1 = mat[g, 1] * vx + mat[g, 4] * vy + mat[g, 7] * vz
    lv2 = mat[g, 2] * vx + mat[g, 5] * vy + mat[g, 8] * vz
    x = -1.0
    if kind == BOX:  # faces in ray_box's order: axis 0, 1, 2, each side −1 then +1
        if abs(lv0) > MINVAL:
            for sol in ((-s0 - lp0) / lv0, (s0 - lp0) / lv0):
                x = _face(x, sol, lp1 + sol * lv1, lp2 + sol * lv2, s1, s2)
        if abs(lv1) > MINVAL:
            for sol in ((-s1 - lp1) / lv1, (s1 - lp1) / lv1):
                x = _face(x, sol, lp0 + sol * lv0, lp2 + sol * lv2, s0, s2)
        if abs(lv2) > MINVAL:
            for sol in ((-s2 - lp2) / lv2, (s2 - lp2) / lv2):
                x = _face(x, sol, lp0 + sol * lv0, lp1 + sol * lv1, s0, s1)
        return x
    # cylinder (ray_cylinder): flat sides, then the round side between them
    if abs(lv2) > MINVAL:
        for sol in ((-s1 - lp2) / lv2, (s1 - lp2) / lv2):
            if sol >= 0:
                p0 = lp0 + sol * lv0
                p1 = lp1 + sol * lv1
                if p0 * p0 + p1 * p1 <= s0 * s0 and (x < 0 or sol < x):
                    x = sol
    a = lv0 * lv0 + lv1 * lv1
    b = lv0 * lp0 + lv1 * lp1
    c = lp0 * lp0 + lp1 * lp1 - s0 * s0
    sol = _quad(a, b, c)
    if sol >= 0 and abs(lp2 + sol * lv2) <= s1 and (x < 0 or sol < x):
        x = sol
    return x


@_inline
def _frame(
    g: int,
    kind: np.ndarray,
    pos: np.ndarray,
    mat: np.ndarray,
    size: np.ndarray,
    ox: float,
    oy: float,
    oz: float,
    out: np.ndarray,
) -> None:
    """What a ray from (ox, oy, oz) m needs of geom ``g`` whatever its direction, into ``out``
    (7,): ``dif`` = pnt − pos (3), the bounding sphere's ``c`` = dif·dif − r² (``ray_sphere``),
    ``lpnt`` = mat' · dif (3, ``ray_map``)."""
    s0, s1, s2 = size[g, 0], size[g, 1], size[g, 2]
    ssz = s0 * s0 + s1 * s1 + s2 * s2 if kind[g] == BOX else s0 * s0 + s1 * s1
    d0, d1, d2 = ox - pos[g, 0], oy - pos[g, 1], oz - pos[g, 2]
    out[0], out[1], out[2] = d0, d1, d2
    out[3] = d0 * d0 + d1 * d1 + d2 * d2 - ssz
    out[4] = mat[g, 0] * d0 + mat[g, 3] * d1 + mat[g, 6] * d2
    out[5] = mat[g, 1] * d0 + mat[g, 4] * d1 + mat[g, 7] * d2
    out[6] = mat[g, 2] * d0 + mat[g, 5] * d1 + mat[g, 8] * d2


@_inline
def _ray_at(
    kind: int,
    g: int,
    mat: np.ndarray,
    size: np.ndarray,
    f: np.ndarray,
    a: float,
    vx: float,
    vy: float,
    vz: float,
) -> float:
    """``mju_rayGeom`` of geom ``g`` for the ray along (vx, vy, vz) (a = its squared length)
    from the point whose ``_frame`` is ``f``: −1 if it misses the bounding sphere."""
    if _quad(a, vx * f[0] + vy * f[1] + vz * f[2], f[3]) < 0:
        return -1.0
    return _local_hit(kind, g, mat, size, f[4], f[5], f[6], vx, vy, vz)


@_jit
def cast_fans(
    kind: np.ndarray,
    pos: np.ndarray,
    mat: np.ndarray,
    size: np.ndarray,
    rbound: np.ndarray,
    ptr: np.ndarray,
    cand: np.ndarray,
    row: np.ndarray,
    origins: np.ndarray,
    vec: np.ndarray,
    cutoff: np.ndarray,
    geomid: np.ndarray,
    dist: np.ndarray,
) -> None:
    """``mj_multiRay`` for every robot at once: robot ``r``'s fan of rays ``vec[r]`` (k, 3)
    from ``origins[r]`` (3,) m with cut-off ``cutoff[r]`` m against the geoms of candidate row
    ``row[r]`` (−1: no cast, outputs left as they are). Writes the nearest geom id (−1: none)
    into ``geomid`` (n, k) and its distance (−1: none) into ``dist`` (n, k)."""
    n, k = vec.shape[0], vec.shape[1]
    most = 0
    for t in range(ptr.shape[0] - 1):
        most = max(most, ptr[t + 1] - ptr[t])
    live = np.empty(most, dtype=np.intp)
    frames = np.empty((most, 7))
    for r in range(n):
        t = row[r]
        if t < 0:
            continue
        ox, oy, oz = origins[r, 0], origins[r, 1], origins[r, 2]
        m = 0  # the candidates the cut-off leaves (mju_multiRayPrepare), and their frames
        for j in range(ptr[t], ptr[t + 1]):
            g = cand[j]
            e0, e1, e2 = pos[g, 0] - ox, pos[g, 1] - oy, pos[g, 2] - oz
            if not math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) > cutoff[r] + rbound[g]:
                live[m] = g
                _frame(g, kind, pos, mat, size, ox, oy, oz, frames[m])
                m += 1
        for q in range(k):
            vx, vy, vz = vec[r, q, 0], vec[r, q, 1], vec[r, q, 2]
            a = vx * vx + vy * vy + vz * vz
            if a < MINVAL:
                dist[r, q] = -1.0
                continue
            best = -1.0
            hit = -1
            for j in range(m):
                g = live[j]
                d = _ray_at(kind[g], g, mat, size, frames[j], a, vx, vy, vz)
                if d >= 0 and (d < best or best < 0):
                    best = d
                    hit = g
            dist[r, q] = best
            geomid[r, q] = hit


@_jit
def segments_blocked(
    kind: np.ndarray,
    pos: np.ndarray,
    mat: np.ndarray,
    size: np.ndarray,
    ptr: np.ndarray,
    cand: np.ndarray,
    row: np.ndarray,
    starts: np.ndarray,
    units: np.ndarray,
    lengths: np.ndarray,
) -> np.ndarray:
    """bool (m,): ``mj_ray`` from ``starts[j]`` (3,) m along the unit vector ``units[j]``
    against the geoms of candidate row ``row[j]`` hits something nearer than ``lengths[j]``
    m (a row of −1 hits nothing)."""
    out = np.zeros(starts.shape[0], dtype=np.bool_)
    f = np.empty(7)
    for s in range(starts.shape[0]):
        t = row[s]
        if t < 0:
            continue
        ox, oy, oz = starts[s, 0], starts[s, 1], starts[s, 2]
        vx, vy, vz = units[s, 0], units[s, 1], units[s, 2]
        a = vx * vx + vy * vy + vz * vz
        far = lengths[s]
        for j in range(ptr[t], ptr[t + 1]):
            g = cand[j]
            _frame(g, kind, pos, mat, size, ox, oy, oz, f)
            d = _ray_at(kind[g], g, mat, size, f, a, vx, vy, vz)
            if 0 <= d < far:  # the nearest hit is nearer than far iff any hit is
                out[s] = True
                break
    return out


@_jit
def cell_index(v: float, origin: float, cell: float, cells: int) -> int:
    """Column (or row) of a bordered grid (``FootprintGrid``) holding coordinate ``v`` m on an
    axis from ``origin`` m in ``cells`` cells of ``cell`` m: 0 before it, ``cells`` + 1 after."""
    i = math.floor((v - origin) / cell)
    return int(min(max(i, -1.0), float(cells))) + 1


@_jit
def segments_may_cross(
    table: np.ndarray,
    x0: float,
    y0: float,
    cell: float,
    nx: int,
    ny: int,
    piece: float,
    margin: float,
    p0: np.ndarray,
    p1: np.ndarray,
) -> np.ndarray:
    """bool (m,): ``FootprintGrid.may_cross`` of the horizontal segments ``p0[j]`` → ``p1[j]``
    ((m, ≥2) m): each cut into ceil(length / ``piece``) equal pieces, True where a piece's
    bounding box (grown by ``margin`` m) holds a marked cell of the summed-area ``table``
    (grid origin (x0, y0) m, ``cell`` m, nx × ny cells and a border ring)."""
    m = p0.shape[0]
    out = np.zeros(m, dtype=np.bool_)
    w = table.shape[1]
    t = table.ravel()
    for s in range(m):
        x, y = p0[s, 0], p0[s, 1]
        dx, dy = p1[s, 0] - x, p1[s, 1] - y
        count = max(int(math.ceil(math.sqrt(dx * dx + dy * dy) / piece)), 1)
        for k in range(count):
            f0, f1 = k / count, (k + 1) / count
            ax, bx, ay, by = x + f0 * dx, x + f1 * dx, y + f0 * dy, y + f1 * dy
            c0 = cell_index(min(ax, bx) - margin, x0, cell, nx)
            c1 = cell_index(max(ax, bx) + margin, x0, cell, nx) + 1
            r0 = cell_index(min(ay, by) - margin, y0, cell, ny) * w
            r1 = (cell_index(max(ay, by) + margin, y0, cell, ny) + 1) * w
            if t[r1 + c1] - t[r0 + c1] - t[r1 + c0] + t[r0 + c0] > 0:
                out[s] = True
                break
    return out
