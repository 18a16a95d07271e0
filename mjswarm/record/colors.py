"""Robot identity colours, one per robot id, shared by every figure and the video's robot ids.

matplotlib's ``tab10`` cycle without its red (red marks a faulty robot in the figures, as in
the thesis's Fig 91), so robot ``i`` has the same colour in paths.png, fitness.png, tasks.png
and on the video's id labels.
"""

from __future__ import annotations

FAULTY_COLOR = "#d62728"  # the figures' colour for a robot that was faulty at some time
# tab10 without index 3 (its red, FAULTY_COLOR)
_CYCLE = (
    "#1f77b4",
    "#ff7f0e",
    "#2ca02c",
    "#9467bd",
    "#8c564b",
    "#e377c2",
    "#7f7f7f",
    "#bcbd22",
    "#17becf",
)


def robot_color(i: int) -> str:
    """Robot ``i``'s identity colour as ``#rrggbb``."""
    return _CYCLE[i % len(_CYCLE)]


def robot_rgb(i: int) -> tuple[int, int, int]:
    """Robot ``i``'s identity colour as 8-bit (r, g, b)."""
    h = robot_color(i)
    return int(h[1:3], 16), int(h[3:5], 16), int(h[5:7], 16)
