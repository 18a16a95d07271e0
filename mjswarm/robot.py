"""The differential-drive robot model and how it is attached to the arena (thesis §3.1).

Each robot is a copy of ``models/robots/diffdrive.xml`` with its own name scope ``robot{i}/``
and a free joint. Its role is its primary sensor type; it may or may not carry a
communication unit. For the kinematic backend (``run.dynamics = "kinematic"``), which never steps
physics, a robot is one mocap body ``robot{i}/chassis`` with the same geoms and no joints
(``mocap=True``): MuJoCo's parser and compiler are quadratic in a swarm of jointed robots
(26 min for 5,000), and near linear in mocap bodies (BENCHMARKS.md, "Large swarms").

The swarm is attached in bulk (``attach_robots``): ``dm_control.mjcf`` scopes the model once
(``robot_template``) and every robot is that text with its own name, pose and colour. Attaching
each robot through ``dm_control`` cost ~0.1 s per robot, more as the swarm grew (23 s for 200
robots, 65 s for 500 on the shared 2-core machine; now 1.7 and 4.1 s, BENCHMARKS.md).
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from dm_control import mjcf

from mjswarm.paths import ROBOT_XML
from mjswarm.types import DiffDriveParams

# Colours by primary sensor type (role), cycled.
ROLE_RGBA = (
    (0.20, 0.45, 0.80, 1.0),
    (0.85, 0.40, 0.15, 1.0),
    (0.25, 0.65, 0.30, 1.0),
    (0.60, 0.30, 0.70, 1.0),
)

# Geometry of models/robots/diffdrive.xml, in m.
WHEEL_RADIUS = 0.1
TRACK_WIDTH = 0.5
AXLE_HEIGHT = WHEEL_RADIUS  # body origin height above flat ground at rest
CHASSIS_HALF_EXTENTS = (0.3, 0.18, 0.075)
CHASSIS_RADIUS = 0.45  # plan-view radius enclosing chassis and wheels (for keepouts)


@dataclass(frozen=True)
class RobotSpec:
    """One robot: id, start pose (x, y, yaw in rad; z comes from the terrain), primary sensor
    type (its role) and whether it has a communication unit."""

    robot_id: int
    x: float
    y: float
    yaw: float
    primary_type: int
    comm_unit: bool

    @property
    def name(self) -> str:
        return f"robot{self.robot_id}"


def drive_params(max_speed: float, max_turn_rate: float) -> DiffDriveParams:
    """Low-level controller parameters that match the robot model."""
    return DiffDriveParams(
        wheel_radius=WHEEL_RADIUS,
        track_width=TRACK_WIDTH,
        max_speed=max_speed,
        max_turn_rate=max_turn_rate,
    )


def robot_mjcf(spec: RobotSpec, max_speed: float) -> mjcf.RootElement:
    """A robot's MJCF, named ``robot{i}``, coloured by role, wheel-speed range set for
    ``max_speed`` (m/s)."""
    root = mjcf.from_path(str(ROBOT_XML))
    root.model = spec.name
    root.find("geom", "chassis").rgba = ROLE_RGBA[spec.primary_type % len(ROLE_RGBA)]
    wmax = max_speed / WHEEL_RADIUS
    for act in root.actuator.all_children():
        act.ctrllimited = True
        act.ctrlrange = (-wmax, wmax)
    return root


# The default classes every robot's elements use (class names are not part of a compiled model,
# so one set serves the whole swarm; one set per robot made MuJoCo's class lookup grow with it).
ROBOT_CLASS = "robot/"
_SCOPE = "robot0"  # the name scope of the template robot, replaced by each robot's own


@dataclass(frozen=True)
class RobotTemplate:
    """One robot's MJCF as text, scoped by ``dm_control.mjcf`` as an attached ``robot0``:
    ``defaults`` the default classes (one ``<default class="robot/">`` for the whole swarm),
    ``body`` the root body with its free joint and ``actuators`` the two wheel actuators, both
    ``str.format`` templates of ``name`` (the scope, ``robot{i}``), and ``body`` also of ``pos``
    (x y z m), ``quat`` (w x y z) and ``rgba`` (the chassis colour)."""

    defaults: str
    body: str
    actuators: str


@lru_cache(maxsize=8)
def robot_template(max_speed: float, mocap: bool = False) -> RobotTemplate:
    """The template of a robot whose wheel-speed range is set for ``max_speed`` (m/s); with
    ``mocap``, the jointless kinematic robot (``_as_mocap``)."""
    arena = mjcf.RootElement(model="robots")
    frame = arena.attach(robot_mjcf(RobotSpec(0, 0.0, 0.0, 0.0, 0, False), max_speed))
    frame.pos, frame.quat = (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0)
    frame.add("freejoint")
    doc = ET.fromstring(arena.to_xml_string())
    defaults = doc.find(f"default/default[@class='{_SCOPE}/']")
    body = doc.find(f"worldbody/body[@name='{_SCOPE}/']")
    actuators = list(doc.find("actuator"))
    parts = [defaults, body, *actuators]
    text = "".join(ET.tostring(e, encoding="unicode") for e in parts)
    if "{" in text or "}" in text:
        raise ValueError("the robot model's MJCF has braces; it cannot be a str.format template")
    for part in parts:
        for el in part.iter():
            cls = el.get("class")
            if cls is not None and cls.startswith(f"{_SCOPE}/"):
                el.set("class", ROBOT_CLASS + cls[len(_SCOPE) + 1 :])
    body.find(f".//geom[@name='{_SCOPE}/chassis']").set("rgba", "{rgba}")
    if mocap:
        body, actuators = _as_mocap(body), []
    body.set("pos", "{pos}")
    body.set("quat", "{quat}")

    def scoped(elements: list[ET.Element]) -> str:
        text = "".join(ET.tostring(e, encoding="unicode") for e in elements)
        return text.replace(f"{_SCOPE}/", "{name}/")

    return RobotTemplate(
        ET.tostring(defaults, encoding="unicode"), scoped([body]), scoped(actuators)
    )


_ORIENTATIONS = ("quat", "euler", "axisangle", "xyaxes", "zaxis")  # MJCF frame orientations


def _as_mocap(root: ET.Element) -> ET.Element:
    """The robot body tree ``root`` (free joint, chassis body, wheel bodies on hinges) as one
    mocap body named as the chassis body, holding every geom and site where it was: the chassis
    body has the root's frame, and each wheel geom goes to its body's position (the wheel geoms
    sit at their bodies' origins)."""
    chassis = root.find("body")
    flat = ET.Element("body", {"name": chassis.get("name"), "mocap": "true"})
    for el in chassis:
        if el.tag != "body":
            flat.append(el)
            continue
        if any(el.get(a) is not None for a in _ORIENTATIONS):
            raise ValueError("a wheel body turned from the chassis frame cannot be flattened")
        for geom in el.iter("geom"):
            if geom.get("pos") is not None:
                raise ValueError("a wheel geom off its body's origin cannot be flattened")
            geom.set("pos", el.get("pos", "0 0 0"))
            flat.append(geom)
    if chassis.get("pos") is not None or chassis.get("quat") is not None:
        raise ValueError("the chassis body must have its root's frame to be flattened")
    return flat


def _numbers(values: np.ndarray) -> str:
    """MJCF text of a float vector: each value written so that it reads back bit for bit."""
    return " ".join(repr(v) for v in np.asarray(values, dtype=float).tolist())


def attach_robots(
    doc: ET.Element,
    robots: Sequence[RobotSpec],
    ground: np.ndarray,
    normal: np.ndarray,
    max_speed: float,
    at: int,
    mocap: bool = False,
) -> None:
    """Attach ``robots`` to the MJCF document ``doc`` (an ``ET`` tree of a ``<mujoco>`` model),
    each standing on the terrain at its (x, y) — ground heights ``ground`` (n,) m, unit surface
    normals ``normal`` (n, 3) — with its heading and a free joint: their bodies go into
    ``<worldbody>`` at child index ``at``, their actuators at the end of ``<actuator>``, the
    default classes once into ``<default>``. The chassis z axis is the normal and the axle one
    wheel radius off the surface (plus 5 mm), so a robot on a slope starts at rest instead of
    falling onto it. With ``mocap`` each robot is the kinematic backend's jointless mocap body
    (``robot_template``) and has no actuators."""
    if not robots:
        return
    tpl = robot_template(max_speed, mocap)
    normal = np.asarray(normal, dtype=float).reshape(len(robots), 3)
    ground = np.asarray(ground, dtype=float).reshape(len(robots))
    quat, _, _ = standing_frames(normal, np.array([r.yaw for r in robots], dtype=float))
    z = ground + (AXLE_HEIGHT + 0.005) / normal[:, 2]
    rgba = [_numbers(c) for c in ROLE_RGBA]
    bodies = "".join(
        tpl.body.format(
            name=r.name,
            pos=_numbers([r.x, r.y, z[i]]),
            quat=_numbers(quat[i]),
            rgba=rgba[r.primary_type % len(ROLE_RGBA)],
        )
        for i, r in enumerate(robots)
    )
    actuators = "".join(tpl.actuators.format(name=r.name) for r in robots)
    _child(doc, "default").append(ET.fromstring(tpl.defaults))
    world = _child(doc, "worldbody")
    world[at:at] = list(ET.fromstring(f"<worldbody>{bodies}</worldbody>"))
    _child(doc, "actuator").extend(ET.fromstring(f"<actuator>{actuators}</actuator>"))


def _child(doc: ET.Element, tag: str) -> ET.Element:
    """``doc``'s child element ``tag``, added at the end if it has none."""
    found = doc.find(tag)
    return found if found is not None else ET.SubElement(doc, tag)


def standing_frames(
    normal: np.ndarray, yaw: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Orientation of robots standing on surfaces with unit normals ``normal`` (k, 3), heading
    azimuth ``yaw`` (k,) rad: quaternions (k, 4) w x y z, headings and lateral (left) axes
    (k, 3). The rotation is Rz(yaw)·Ry(pitch)·Rx(roll) with pitch and roll such that the
    chassis z axis is the normal."""
    c, s = np.cos(yaw), np.sin(yaw)
    nx = c * normal[:, 0] + s * normal[:, 1]  # normal in the yawed frame
    ny = c * normal[:, 1] - s * normal[:, 0]
    nz = normal[:, 2]
    pitch = np.arctan2(nx, nz)
    roll = np.arctan2(-ny, np.hypot(nx, nz))
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    heading = _columns(c * cp, s * cp, -sp)
    lateral = _columns(c * sp * sr - s * cr, s * sp * sr + c * cr, cp * sr)
    cy2, sy2 = np.cos(0.5 * yaw), np.sin(0.5 * yaw)
    cp2, sp2 = np.cos(0.5 * pitch), np.sin(0.5 * pitch)
    cr2, sr2 = np.cos(0.5 * roll), np.sin(0.5 * roll)
    quat = _columns(
        cr2 * cp2 * cy2 + sr2 * sp2 * sy2,
        sr2 * cp2 * cy2 - cr2 * sp2 * sy2,
        cr2 * sp2 * cy2 + sr2 * cp2 * sy2,
        cr2 * cp2 * sy2 - sr2 * sp2 * cy2,
    )
    return quat, heading, lateral


def _columns(*columns: np.ndarray) -> np.ndarray:
    """``np.column_stack`` of float columns (k,) each: (k, len(columns)), without its
    per-call overhead."""
    out = np.empty((len(columns[0]), len(columns)))
    for j, column in enumerate(columns):
        out[:, j] = column
    return out
