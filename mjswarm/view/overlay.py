"""What the live view draws over the world, as plain data (:class:`OverlayGeom`), and the one
function that writes it into a MuJoCo scene (:func:`draw`).

The builder reads a :class:`~mjswarm.sim.Simulation` and the controllers' last outputs; it
draws, per robot, a disc above the robot in its allocation state's colour (free, manager,
worker, faulty; labelled with the robot id) and its primary-sensor range (PSR, thesis §3.2.3.1)
as a ring that follows the terrain; for the selected robot a highlight ring and its force
arrows (the coordinated force and every active behavior's, thesis §3.2, ``force_scale`` m per
unit of potential-field force); every task source not done as a column in its state's colour
(waiting, open, executing), labelled ``T<id>`` (and ``k=κ`` when it needs more than one robot); and this tick's communication links.

Building needs no OpenGL, so the overlay is tested offscreen: :func:`build_overlay` returns the
geoms, :func:`draw` fills any ``mujoco.MjvScene`` (the viewer's user scene, or one made for a
test) and stops at the scene's ``maxgeom``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from mjswarm.record.force_colors import behavior_rgb
from mjswarm.record.run_log import STATE_RGBA, TASK_RGBA, robot_states, task_sources
from mjswarm.robot import ROLE_RGBA

if TYPE_CHECKING:
    from mjswarm.sim import Simulation

_EYE = np.eye(3).ravel()
_DISC = int(mujoco.mjtGeom.mjGEOM_CYLINDER)
_LINE = int(mujoco.mjtGeom.mjGEOM_LINE)
_ARROW = int(mujoco.mjtGeom.mjGEOM_ARROW)
MARKER_LIFT = 0.6  # m: state discs float this high above the robot's body origin
FORCE_LIFT = 0.3  # m: force arrows start this high above the body origin
RING_LIFT = 0.08  # m: sensor rings float this high above the terrain
LINK_LIFT = 0.5  # m: communication links are drawn this high above the body origins
LINK_RGBA = (0.5, 0.8, 1.0, 0.9)
SELECTED_RGBA = (1.0, 1.0, 1.0, 1.0)


@dataclass(frozen=True)
class OverlayStyle:
    """How big things are drawn: ``marker_radius`` m of the state discs (default: visible from
    a camera over the whole region, ``world size / 120``, at least 0.4 m), ``force_scale`` m of
    arrow per unit of force, ``ring_segments`` line segments per sensor ring, line widths in
    pixels."""

    marker_radius: float = 0.4
    force_scale: float = 0.1  # the brain's forces are ~20-130 units: arrows of 2-13 m
    ring_segments: int = 32
    ring_width: float = 2.0
    link_width: float = 2.0
    arrow_width: float = 0.06  # m

    @classmethod
    def for_world(cls, world_size: float, robots: int = 5, **kw: float) -> OverlayStyle:
        """The default style for a square world of side ``world_size`` m and ``robots``
        robots (coarser rings from 50 robots on: the overlay is rebuilt every frame)."""
        kw.setdefault("ring_segments", 32 if robots <= 50 else 12)
        return cls(marker_radius=max(0.4, world_size / 120.0), **kw)


@dataclass(frozen=True)
class OverlayGeom:
    """One geom of the overlay. ``what`` says what it shows: ``state`` (robot ``robot``),
    ``range``, ``selected``, ``force:<behavior>`` / ``force:final``, ``task``, ``link``.
    Primitives have ``pos`` and ``size`` (MuJoCo's geom size, m); connectors (lines, arrows)
    have ``start``, ``end`` and ``width`` (pixels for lines, m for arrows)."""

    what: str
    type: int
    rgba: tuple[float, float, float, float]
    robot: int = -1
    pos: np.ndarray | None = None
    size: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start: np.ndarray | None = None
    end: np.ndarray | None = None
    width: float = 0.0
    label: str = ""
    extra: dict = field(default_factory=dict)


def _ring(
    sim: Simulation, centre: np.ndarray, radius: float, segments: int
) -> tuple[np.ndarray, np.ndarray]:
    """Start and end points (segments, 3) of a ring of ``radius`` m around ``centre`` that
    follows the terrain (``RING_LIFT`` above it), so no hill cuts it."""
    ang = np.linspace(0.0, 2.0 * np.pi, segments + 1)
    x = centre[0] + radius * np.cos(ang)
    y = centre[1] + radius * np.sin(ang)
    z = np.asarray(sim.world.terrain.height(x, y), dtype=float) + RING_LIFT
    pts = np.column_stack([x, y, z])
    return pts[:-1], pts[1:]


def build_overlay(
    sim: Simulation, outputs: list, selected: int | None, style: OverlayStyle
) -> list[OverlayGeom]:
    """The overlay of the simulation's current state (``outputs``: the last tick's controller
    outputs, empty before the first tick; ``selected``: the robot whose forces are drawn)."""
    pos = np.asarray(sim.data.xpos[sim.backend.body], dtype=float)
    states = robot_states(sim, outputs)
    psr = sim.scenario.sensors.psr
    geoms: list[OverlayGeom] = []
    for i in range(sim.n):
        geoms.append(
            OverlayGeom(
                "state",
                _DISC,
                STATE_RGBA[states[i]],
                robot=i,
                pos=pos[i] + (0.0, 0.0, MARKER_LIFT),
                size=(style.marker_radius, 0.05, 0.0),
                label=str(i),
                extra={"state": states[i]},
            )
        )
    for i, spec in enumerate(sim.world.robots):
        rgba = ROLE_RGBA[spec.primary_type % len(ROLE_RGBA)]  # opaque: thin lines stay legible
        for a, b in zip(*_ring(sim, pos[i], psr, style.ring_segments), strict=True):
            geoms.append(
                OverlayGeom("range", _LINE, rgba, robot=i, start=a, end=b, width=style.ring_width)
            )
    if selected is not None and 0 <= selected < sim.n:
        geoms.extend(_selected(sim, pos[selected], selected, outputs, style))
    for src, state in task_sources(sim):
        p = np.asarray(src.position, dtype=float)
        geoms.append(
            OverlayGeom(
                "task",
                _DISC,
                TASK_RGBA[state],
                pos=p + (0.0, 0.0, 0.75),
                size=(max(0.5, style.marker_radius), 0.75, 0.0),
                label=f"T{src.task_id}" + (f" k={src.kappa}" if src.kappa > 1 else ""),
                extra={"task_id": src.task_id, "state": state},
            )
        )
    lift = np.array([0.0, 0.0, LINK_LIFT])
    for a, b in getattr(sim, "comm_links", None) or ():
        geoms.append(
            OverlayGeom(
                "link",
                _LINE,
                LINK_RGBA,
                start=pos[a] + lift,
                end=pos[b] + lift,
                width=style.link_width,
                extra={"sender": a, "receiver": b},
            )
        )
    return geoms


def _selected(
    sim: Simulation, p: np.ndarray, i: int, outputs: list, style: OverlayStyle
) -> list[OverlayGeom]:
    """The selected robot's highlight ring and force arrows."""
    out = [
        OverlayGeom("selected", _LINE, SELECTED_RGBA, robot=i, start=a, end=b, width=3.0)
        for a, b in zip(*_ring(sim, p, 1.6 * style.marker_radius, 24), strict=True)
    ]
    if i >= len(outputs):
        return out
    o = outputs[i]
    origin = p + (0.0, 0.0, FORCE_LIFT)
    forces = {"final": o.force, **dict(sorted(o.behavior_forces.items()))}
    for name, f in forces.items():
        v = np.asarray(f, dtype=float)[:3] * style.force_scale
        if not np.all(np.isfinite(v)) or float(np.linalg.norm(v)) < 1e-6:
            continue  # an inactive behavior: no arrow
        r, g, b = behavior_rgb(name)
        out.append(
            OverlayGeom(
                f"force:{name}",
                _ARROW,
                (r / 255.0, g / 255.0, b / 255.0, 1.0),
                robot=i,
                start=origin,
                end=origin + v,
                width=style.arrow_width,
            )
        )
    return out


def draw(scn: mujoco.MjvScene, geoms: list[OverlayGeom]) -> int:
    """Replace the scene's geoms by ``geoms`` (as many as ``scn.maxgeom`` allows); returns how
    many were drawn."""
    scn.ngeom = 0
    for og in geoms[: scn.maxgeom]:
        g = scn.geoms[scn.ngeom]
        rgba = np.asarray(og.rgba, dtype=np.float32)
        if og.start is None:
            mujoco.mjv_initGeom(g, og.type, np.asarray(og.size, dtype=float), og.pos, _EYE, rgba)
        else:
            mujoco.mjv_initGeom(g, og.type, np.zeros(3), np.zeros(3), _EYE, rgba)
            mujoco.mjv_connector(g, og.type, og.width, og.start, og.end)
        g.specular = 0.0  # keep state colours readable under bright light
        if og.label:
            g.label = og.label
        scn.ngeom += 1
    return scn.ngeom
