"""The video's heads-up display, drawn onto each rendered frame with Pillow.

Left panel: the scenario's name, the simulated time (large), the video's speed-up and the
tasks completed / active. Right panel: the legend of robot-state, task-state and sensor-ring
colours, and one line per robot (its id in its identity colour, as in the figures, and its
state). Every robot also gets its id in a small tag beside its marker in the scene. Sizes scale
with the frame's height (designed at 720 px).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from mjswarm.record.colors import robot_rgb
from mjswarm.record.run_log import STATE_RGBA, TASK_RGBA

PANEL_RGBA = (12, 16, 24, 185)  # translucent dark panels
TEXT = (240, 240, 240)
DIM = (170, 178, 190)


@dataclass(frozen=True)
class RobotTag:
    """One robot on the HUD: id, state, the pixel of its marker (x right, y down) and the
    marker's radius there (px), or None when it is off screen."""

    robot: int
    state: str
    pixel: tuple[float, float] | None
    radius_px: float = 0.0


@dataclass(frozen=True)
class HudInfo:
    """What the HUD shows: scenario name, simulated time ``t`` s, video speed-up (simulated s
    per video s, None for a still), tasks completed and active, the robots, and the colour of
    the sensor rings (RGBA in [0, 1])."""

    scenario: str
    t: float
    speed: float | None
    tasks_done: int
    tasks_active: int
    robots: tuple[RobotTag, ...]
    ring_rgba: tuple[float, ...] = (0.2, 0.45, 0.8, 1.0)


@functools.cache
def _font(px: int, bold: bool = False):
    from matplotlib import font_manager
    from PIL import ImageFont

    path = font_manager.findfont(
        font_manager.FontProperties(family="DejaVu Sans", weight="bold" if bold else "normal")
    )
    return ImageFont.truetype(path, px)


def _rgb(rgba) -> tuple[int, int, int]:
    return tuple(int(round(255 * c)) for c in rgba[:3])  # type: ignore[return-value]


def clock(t: float) -> str:
    """``mm:ss.s`` (or ``h:mm:ss`` from an hour) of a simulated time ``t`` s."""
    if t >= 3600.0:
        h, rem = divmod(int(t), 3600)
        return f"{h}:{rem // 60:02d}:{rem % 60:02d}"
    m, s = divmod(t, 60.0)
    return f"{int(m):02d}:{s:04.1f}"


def draw_hud(frame: np.ndarray, info: HudInfo) -> np.ndarray:
    """``frame`` (H, W, 3) uint8 with the HUD drawn on it (a new array)."""
    from PIL import Image, ImageDraw

    h, w = frame.shape[:2]
    k = h / 720.0
    img = Image.fromarray(frame).convert("RGBA")
    layer = Image.new("RGBA", img.size, (0, 0, 0, 0))
    d = ImageDraw.Draw(layer)
    pad, gap = round(14 * k), round(6 * k)
    small, body = _font(max(8, round(15 * k))), _font(max(9, round(17 * k)))
    big = _font(max(12, round(44 * k)), bold=True)
    bold = _font(max(9, round(17 * k)), bold=True)
    panel_w = round(250 * k)

    # left: name, clock, speed, tasks
    x0, y = pad, pad
    lines = [
        (info.scenario, small, DIM),
        (clock(info.t), big, TEXT),
        (f"t = {info.t:.1f} s" + (f"   ×{info.speed:g} speed" if info.speed else ""), body, TEXT),
        (f"tasks done {info.tasks_done}   active {info.tasks_active}", body, TEXT),
    ]
    height = sum(d.textbbox((0, 0), text, font=f)[3] + gap for text, f, _ in lines) + 2 * gap
    d.rounded_rectangle((x0, y, x0 + panel_w, y + height), radius=round(8 * k), fill=PANEL_RGBA)
    y += gap
    for text, f, col in lines:
        d.text((x0 + gap * 2, y), text, font=f, fill=col)
        y += d.textbbox((0, 0), text, font=f)[3] + gap

    # right: legend and robots
    sw = round(14 * k)  # swatch size
    row = round(22 * k)
    entries: list[tuple[str, tuple[int, int, int], str]] = []
    entries += [(f"robot {s}", _rgb(c), "dot") for s, c in STATE_RGBA.items()]
    entries += [(f"task {s}", _rgb(c), "box") for s, c in TASK_RGBA.items()]
    entries += [("sensor range (PSR)", _rgb(info.ring_rgba), "ring")]
    n_rows = len(entries) + 1 + len(info.robots)
    x0 = w - pad - panel_w
    y = pad
    d.rounded_rectangle(
        (x0, y, x0 + panel_w, y + n_rows * row + 3 * gap), radius=round(8 * k), fill=PANEL_RGBA
    )
    y += gap
    for text, col, kind in entries:
        cx, cy = x0 + 2 * gap + sw // 2, y + row // 2
        box = (cx - sw // 2, cy - sw // 2, cx + sw // 2, cy + sw // 2)
        if kind == "dot":
            d.ellipse(box, fill=col, outline=(20, 20, 20))
        elif kind == "box":
            d.rectangle(box, fill=col)
        else:
            d.ellipse(box, outline=col, width=max(2, round(3 * k)))
        d.text((cx + sw, cy), text, font=small, fill=TEXT, anchor="lm")
        y += row
    y += gap
    for r in info.robots:
        cy = y + row // 2
        tag = f"R{r.robot}"
        d.text((x0 + 2 * gap, cy), tag, font=bold, fill=robot_rgb(r.robot), anchor="lm")
        d.text((x0 + 2 * gap + round(48 * k), cy), r.state, font=small, fill=TEXT, anchor="lm")
        y += row

    # id tags beside the markers, placed so that they do not cover each other or other markers
    for r, rect, leader in _place_tags(d, info.robots, bold, k, (w, h)):
        m = round(3 * k)
        col = (*robot_rgb(r.robot), 255)
        d.line(leader, fill=(15, 15, 15, 255), width=max(2, round(4 * k)))
        d.line(leader, fill=col, width=max(1, round(2 * k)))
        (px, py), dot = leader[0], 3 * k
        d.ellipse((px - dot, py - dot, px + dot, py + dot), fill=col, outline=(15, 15, 15))
        d.rounded_rectangle(rect, radius=m, fill=(*robot_rgb(r.robot), 235), outline=(15, 15, 15))
        cx, cy = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
        d.text((cx, cy), str(r.robot), font=bold, fill=(255, 255, 255), anchor="mm")
    return np.asarray(Image.alpha_composite(img, layer).convert("RGB"))


def _overlaps(a, b) -> bool:
    return a[0] < b[2] and b[0] < a[2] and a[1] < b[3] and b[1] < a[3]


# Directions (screen degrees, y up) tried in turn for a robot's id tag: up-right first.
_TAG_ANGLES = (45.0, 135.0, -45.0, -135.0, 90.0, -90.0, 0.0, 180.0)


def _place_tags(d, robots: tuple[RobotTag, ...], font, k: float, size: tuple[int, int]):
    """(robot, tag rectangle, leader line from the marker to the tag) for every robot on
    screen: each tag beside its marker where it covers no earlier tag and no other marker,
    further out when the close places are taken."""
    w, h = size
    shown = [
        r for r in robots if r.pixel is not None and 0 <= r.pixel[0] < w and 0 <= r.pixel[1] < h
    ]
    taken = [
        (r.pixel[0] - r.radius_px, r.pixel[1] - r.radius_px, r.pixel[0] + r.radius_px, r.pixel[1] + r.radius_px)
        for r in shown
    ]  # fmt: skip
    m = 3 * k
    out = []
    for idx, r in enumerate(shown):
        px, py = r.pixel
        x0, y0, x1, y1 = d.textbbox((0, 0), str(r.robot), font=font, anchor="mm")
        tw, th = (x1 - x0) + 2 * m, (y1 - y0) + 2 * m
        others = taken[:idx] + taken[idx + 1 :]
        choice = None
        for ring in range(6):
            dist = r.radius_px + 2 * k + ring * (th + 2 * k)
            for ang in _TAG_ANGLES:
                c, s_ = np.cos(np.radians(ang)), np.sin(np.radians(ang))
                cx = px + c * (dist + tw / 2 * abs(c) ** 0.5)
                cy = py - s_ * (dist + th / 2 * abs(s_) ** 0.5)
                rect = (cx - tw / 2, cy - th / 2, cx + tw / 2, cy + th / 2)
                inside = rect[0] >= 0 and rect[1] >= 0 and rect[2] < w and rect[3] < h
                if inside and not any(_overlaps(rect, o) for o in others):
                    choice = (rect, ring)
                    break
            if choice:
                break
        if choice is None:
            c = 0.5**0.5
            rect = (
                px + r.radius_px * c,
                py - r.radius_px * c - th,
                px + r.radius_px * c + tw,
                py - r.radius_px * c,
            )
            choice = (rect, 0)  # fmt: skip
        rect, ring = choice
        cx, cy = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
        leader = [(px, py), (cx, cy)]
        taken.append(rect)
        out.append((r, tuple(round(v) for v in rect), leader))
    return out
