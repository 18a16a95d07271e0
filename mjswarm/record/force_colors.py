"""One colour per behavior's potential-field force, shared by the Rerun recording and the live
view, so an arrow means the same behavior in both. Names are the behaviors' own
(``controllers/behaviors/*``, thesis §3.2); a name not listed gets a colour from its hash."""

from __future__ import annotations

import zlib

FINAL_RGB = (255, 255, 255)  # the coordinated force the low-level controller follows
BEHAVIOR_RGB = {
    "obstacle_avoidance": (230, 80, 80),
    "robot_separation": (250, 150, 80),
    "target_reaching": (80, 200, 120),
    "adaptive_wander": (90, 140, 240),
    "heuristic_wander": (60, 210, 210),
    "communication": (200, 100, 220),
    "environment_monitor": (240, 200, 60),
    "physical_situation": (160, 160, 160),
    "state_evaluation": (190, 150, 110),
}
_SPARE = ((120, 220, 60), (220, 60, 160), (60, 120, 200), (200, 200, 200))


def behavior_rgb(name: str) -> tuple[int, int, int]:
    """RGB 0-255 of a behavior's force arrow (``"final"``: the coordinated force)."""
    if name == "final":
        return FINAL_RGB
    rgb = BEHAVIOR_RGB.get(name)
    return rgb if rgb is not None else _SPARE[zlib.crc32(name.encode()) % len(_SPARE)]
