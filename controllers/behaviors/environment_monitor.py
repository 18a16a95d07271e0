"""Environment monitor behavior (thesis §3.2.2.7, §3.2.3.7): repulsion from terrain points whose
slope exceeds the limit α_s_thr and from banned regions while their time window is open.

Slope points come from the sensors (``Perception.steep_points``). A banned region
(``WorldConfig.banned``: rectangle x0, y0, x1, y1 m, banned for start ≤ t < stop s) repels from
its point nearest the robot; inside a region the robot is pushed towards the nearest edge at
full strength (distance 0). As with robot separation, the printed direction (P_S − P_R) is
reversed so the force repels, as the text says.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from controllers.behaviors.base import QUIET, Behavior, BehaviorOutput, Stimulus
from controllers.fields import FieldParams, field_response, force_magnitude

_NO_RECTS = np.zeros((0, 4))
_NO_RECTS.flags.writeable = False


def banned_rects(regions: Sequence, time: float) -> np.ndarray:
    """(k, 4) rectangles (x0, y0, x1, y1) of the regions banned at ``time`` s."""
    rects = [r.rect for r in regions if r.start <= time < r.stop]
    return np.array(rects, dtype=float).reshape(-1, 4)


def banned_region_force(
    position: np.ndarray, rects: np.ndarray, params: FieldParams
) -> tuple[np.ndarray, np.ndarray]:
    """Repulsion (3,) from rectangles ``rects`` (k, 4) and each rectangle's distance (k,) m."""
    if len(rects) == 0:
        return np.zeros(3), np.zeros(0)
    xy = position[:2]
    lo, hi = rects[:, :2], rects[:, 2:]
    near = np.clip(xy, lo, hi)
    diff = xy - near  # away from the region when outside
    dist = np.linalg.norm(diff, axis=1)
    inside = dist < 1e-9
    if np.any(inside):
        # distances to the four edges; push out through the nearest one
        edges = np.concatenate(
            [xy - lo[inside], hi[inside] - xy], axis=1
        )  # left, bottom, right, top
        k = np.argmin(edges, axis=1)
        out = np.array([[-1.0, 0.0], [0.0, -1.0], [1.0, 0.0], [0.0, 1.0]])[k]
        diff[inside] = out
    mag = force_magnitude(dist, params)
    unit = diff / np.maximum(np.linalg.norm(diff, axis=1, keepdims=True), 1e-12)
    f2 = (mag[:, None] * unit).sum(axis=0)
    return np.array([f2[0], f2[1], 0.0]), dist


class EnvironmentMonitor(Behavior):
    """Repulsive environment monitor field from slope-over-limit points and banned regions."""

    name = "environment_monitor"

    def __init__(self, params: FieldParams, banned: Sequence = ()) -> None:
        self.params = params
        self.banned = tuple(banned)

    def respond(self, stimulus: Stimulus) -> BehaviorOutput:
        p = stimulus.perception
        steep = p.steep_points
        rects = banned_rects(self.banned, p.time) if self.banned else _NO_RECTS
        if len(steep) == 0 and len(rects) == 0:
            return QUIET
        f_slope, d_slope, triggered = field_response(p.position, steep, self.params, attract=False)
        f_ban, d_ban = banned_region_force(p.position, rects, self.params)
        dist = np.concatenate([d_slope, d_ban])
        if not triggered and len(d_ban):
            triggered = bool((force_magnitude(d_ban, self.params) > 0).any())
        info = {
            "nearest": float(dist.min()),
            "slope_points": float(len(steep)),
            "banned_regions": float(len(rects)),
        }
        return BehaviorOutput(f_slope + f_ban, triggered, info)
