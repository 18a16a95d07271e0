"""Steps 3-4 of the tangential field (§3.2.3.2), compiled by numba: the tangent of each
robot's boundary curve at its nearest particle.

The least-squares cubic through a robot's boundary points (degree k − 1 when it has k < 4) is
fitted in the frame whose ordinate points from the nearest point to the robot, on abscissae
scaled by their spread, and its slope at the nearest point gives the tangent. Per robot that
is a least-squares problem of at most 7 × 4: solved by Householder QR in one compiled pass
over the robots, where numpy needed a pseudo-inverse (an SVD through LAPACK) per group of
robots with the same number of points. The two agree to rounding (tests/test_behaviors.py
checks the slopes against ``np.linalg.lstsq``).
"""

from __future__ import annotations

import math

import numba
import numpy as np

__all__ = ["boundary_slope_tangents"]

_SPREAD_MIN = 1e-6  # m: below this spread of abscissae the slope is left 0
_RANK_TOL = 1e-12  # a QR pivot this small against the first marks a dependent column


@numba.njit(cache=True, nogil=True)
def boundary_slope_tangents(
    pts: np.ndarray, counts: np.ndarray, robots_xy: np.ndarray
) -> np.ndarray:
    """Unit tangents (k, 2) at k robots' nearest boundary points: robot ``r`` at
    ``robots_xy[r]`` (k, 2) m has ``counts[r]`` boundary points, rows ``pts[r, :counts[r]]``
    of ``pts`` (k, m, 2) m, nearest first. The slope is that of the least-squares polynomial
    of degree min(3, counts − 1) through them at the nearest point; a robot with fewer than 2
    points, or with abscissae spread less than 1e-6 m, gets slope 0 (the tangent across the
    robot line). Columns the points cannot determine (fewer distinct abscissae than the
    degree needs) are dropped, which lowers the degree."""
    k = pts.shape[0]
    out = np.empty((k, 2))
    a = np.empty(pts.shape[1])
    b = np.empty(pts.shape[1])
    q = np.empty((pts.shape[1], 4))
    for r in range(k):
        c = counts[r]
        x0, y0 = pts[r, 0, 0], pts[r, 0, 1]
        vx, vy = robots_xy[r, 0] - x0, robots_xy[r, 1] - y0
        nv = math.sqrt(vx * vx + vy * vy)
        if nv > 1e-9:
            vx, vy = vx / nv, vy / nv
        else:
            vx, vy = 0.0, 1.0
        ux, uy = vy, -vx
        lo, hi = math.inf, -math.inf
        for j in range(c):
            rx, ry = pts[r, j, 0] - x0, pts[r, j, 1] - y0
            a[j] = rx * ux + ry * uy  # abscissa, across the robot line
            b[j] = rx * vx + ry * vy  # ordinate, towards the robot
            lo, hi = min(lo, a[j]), max(hi, a[j])
        slope = 0.0
        spread = hi - lo
        if c >= 2 and spread > _SPREAD_MIN:
            slope = _slope_at_zero(a, b, c, spread, q) / spread
        tx, ty = ux + slope * vx, uy + slope * vy
        nt = math.sqrt(tx * tx + ty * ty)
        out[r, 0], out[r, 1] = tx / nt, ty / nt
    return out


@numba.njit(cache=True, nogil=True, inline="always")
def _slope_at_zero(a: np.ndarray, b: np.ndarray, c: int, spread: float, q: np.ndarray) -> float:
    """d b / d x at x = 0 of the least-squares polynomial of degree min(3, c − 1) through
    (x_j, b_j) = (a_j / spread, b_j), j < c: its linear coefficient, by Householder QR of the
    Vandermonde matrix (``q``: scratch (≥ c, 4)); a column whose pivot falls below
    1e-12 of the first is dropped, with every higher one."""
    p = min(3, c - 1) + 1
    rhs = np.empty(c)
    for j in range(c):
        x = a[j] / spread
        q[j, 0] = 1.0
        q[j, 1] = x
        q[j, 2] = x * x
        q[j, 3] = x * x * x
        rhs[j] = b[j]
    diag = np.zeros(4)
    used = p
    for col in range(p):
        norm = 0.0
        for j in range(col, c):
            norm += q[j, col] * q[j, col]
        norm = math.sqrt(norm)
        if col > 0 and norm <= _RANK_TOL * abs(diag[0]):
            used = col
            break
        alpha = -norm if q[col, col] >= 0.0 else norm
        # the reflector v = column − alpha·e, kept in place of the column
        q[col, col] -= alpha
        vv = 0.0
        for j in range(col, c):
            vv += q[j, col] * q[j, col]
        if vv > 0.0:
            for other in range(col + 1, p):
                s = 0.0
                for j in range(col, c):
                    s += q[j, col] * q[j, other]
                s = 2.0 * s / vv
                for j in range(col, c):
                    q[j, other] -= s * q[j, col]
            s = 0.0
            for j in range(col, c):
                s += q[j, col] * rhs[j]
            s = 2.0 * s / vv
            for j in range(col, c):
                rhs[j] -= s * q[j, col]
        diag[col] = alpha
    if used < 2:
        return 0.0
    coef = np.zeros(4)
    for col in range(used - 1, -1, -1):  # back substitution: R coef = Qᵀ b
        s = rhs[col]
        for other in range(col + 1, used):
            s -= q[col, other] * coef[other]  # R above its diagonal
        coef[col] = s / diag[col]
    return coef[1]
