"""The live view: the overlay it draws (built and drawn offscreen), its keys, and the real
viewer opened, stepped and closed under a virtual X server."""

from __future__ import annotations

import os
import shutil
import struct
import subprocess
import sys
import time
from collections import Counter
from pathlib import Path

import mujoco
import numpy as np
import pytest

from mjswarm.cli import main
from mjswarm.record.force_colors import behavior_rgb
from mjswarm.record.run_log import STATE_RGBA, TASK_RGBA, task_sources
from mjswarm.robot import ROLE_RGBA
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand
from mjswarm.view.live import (
    KEY_DOWN,
    KEY_ENTER,
    KEY_EQUAL,
    KEY_MINUS,
    KEY_SPACE,
    KEY_UP,
    Controls,
    hud_text,
)
from mjswarm.view.overlay import OverlayStyle, build_overlay, draw

FORCE = np.array([1.0, 0.5, 0.0])
AVOID = np.array([-0.5, 0.25, 0.0])


class Scripted:
    """Creeps forward; robot 0 is a manager, the others free; a final force and one behavior
    force (obstacle avoidance) for everyone."""

    def __init__(self, robot_id: int) -> None:
        self.robot_id = robot_id

    def step(self, perception, inbox=()):
        return ControlOutput(
            WheelCommand(1.0, 1.0),
            force=FORCE,
            behavior_forces={"obstacle_avoidance": AVOID, "idle": np.zeros(3)},
            role="manager" if self.robot_id == 0 else "free",
        )


def _sim(ticks: int = 3) -> tuple[Simulation, list]:
    scenario = default_scenario(["swarm.count=3", "world.obstacles.walls=false"])
    sim = Simulation(scenario, controller_factory=lambda i, s, d, r: Scripted(i))
    outputs = []
    for _ in range(ticks):
        outputs = sim.step().outputs
    return sim, outputs


def test_overlay_shows_every_robot_in_its_state_colour_with_its_id():
    sim, outputs = _sim()
    sim.faulty[2] = True
    geoms = build_overlay(sim, outputs, selected=None, style=OverlayStyle(marker_radius=0.8))
    states = [g for g in geoms if g.what == "state"]
    pos = sim.data.xpos[sim.backend.body]
    assert [g.robot for g in states] == [0, 1, 2]
    assert [g.label for g in states] == ["0", "1", "2"]
    assert [g.rgba for g in states] == [
        STATE_RGBA["manager"],
        STATE_RGBA["free"],
        STATE_RGBA["faulty"],
    ]
    for g in states:  # a disc of the marker radius right above its robot
        np.testing.assert_allclose(g.pos[:2], pos[g.robot, :2])
        assert g.pos[2] > pos[g.robot, 2]
        assert g.size[0] == pytest.approx(0.8)


def test_sensor_rings_lie_at_the_primary_sensor_range_on_the_terrain():
    sim, outputs = _sim()
    style = OverlayStyle(ring_segments=20)
    geoms = build_overlay(sim, outputs, selected=None, style=style)
    rings = [g for g in geoms if g.what == "range"]
    assert Counter(g.robot for g in rings) == {0: 20, 1: 20, 2: 20}
    pos = sim.data.xpos[sim.backend.body]
    psr = sim.scenario.sensors.psr
    for g in rings:
        for p in (g.start, g.end):
            assert np.hypot(*(p[:2] - pos[g.robot, :2])) == pytest.approx(psr)
            assert p[2] > sim.world.terrain.height(p[0], p[1])  # above the ground, never cut
    # the segments close the ring: each robot's ends are its starts
    for i in range(3):
        own = [g for g in rings if g.robot == i]
        np.testing.assert_allclose(own[-1].end, own[0].start, atol=1e-9)


def test_selected_robot_gets_its_force_arrows_and_no_other_robot_does():
    sim, outputs = _sim()
    style = OverlayStyle(force_scale=2.0)
    geoms = build_overlay(sim, outputs, selected=1, style=style)
    arrows = {g.what: g for g in geoms if g.what.startswith("force:")}
    assert set(arrows) == {"force:final", "force:obstacle_avoidance"}  # a zero force: no arrow
    assert {g.robot for g in arrows.values()} == {1}
    for name, f in (("final", FORCE), ("obstacle_avoidance", AVOID)):
        g = arrows[f"force:{name}"]
        np.testing.assert_allclose(g.end - g.start, 2.0 * f)
        np.testing.assert_allclose(g.start[:2], sim.data.xpos[sim.backend.body[1], :2])
        assert g.rgba[:3] == pytest.approx(tuple(c / 255 for c in behavior_rgb(name)))
    assert any(g.what == "selected" and g.robot == 1 for g in geoms)
    assert not any(g.what.startswith("force:") for g in build_overlay(sim, outputs, None, style))


def test_tasks_and_comm_links_are_drawn_where_they_are():
    sim, outputs = _sim()
    sim.comm_links = [(0, 1), (2, 0)]
    geoms = build_overlay(sim, outputs, selected=None, style=OverlayStyle())
    tasks = [g for g in geoms if g.what == "task"]
    shown = task_sources(sim)
    assert len(tasks) == len(shown) > 0
    for g, (src, state) in zip(tasks, shown, strict=True):
        np.testing.assert_allclose(g.pos[:2], np.asarray(src.position)[:2])
        assert g.rgba == TASK_RGBA[state]
        assert g.label.startswith(f"T{src.task_id}")
    links = [g for g in geoms if g.what == "link"]
    pos = sim.data.xpos[sim.backend.body]
    assert [(g.extra["sender"], g.extra["receiver"]) for g in links] == [(0, 1), (2, 0)]
    np.testing.assert_allclose(links[1].start[:2], pos[2, :2])
    np.testing.assert_allclose(links[1].end[:2], pos[0, :2])


def test_draw_fills_a_scene_and_stops_at_its_capacity():
    sim, outputs = _sim()
    geoms = build_overlay(sim, outputs, selected=0, style=OverlayStyle())
    scn = mujoco.MjvScene(sim.model, maxgeom=len(geoms) + 10)
    assert draw(scn, geoms) == len(geoms) == scn.ngeom
    first = scn.geoms[0]
    assert first.label == "0"
    np.testing.assert_allclose(first.rgba, STATE_RGBA["manager"], atol=1e-6)
    np.testing.assert_allclose(first.pos, geoms[0].pos, atol=1e-5)
    arrow = next(k for k, g in enumerate(geoms) if g.what == "force:final")
    assert scn.geoms[arrow].type == mujoco.mjtGeom.mjGEOM_ARROW
    np.testing.assert_allclose(scn.geoms[arrow].pos, geoms[arrow].start, atol=1e-5)
    small = mujoco.MjvScene(sim.model, maxgeom=7)
    assert draw(small, geoms) == 7
    assert draw(scn, geoms[:2]) == 2  # redrawing replaces, never appends


def test_keys_pause_step_change_speed_and_select():
    c = Controls(n=3)
    c.press(KEY_ENTER)
    assert c.steps == 0  # a single step only while paused
    c.press(KEY_SPACE)
    c.press(KEY_ENTER)
    c.press(KEY_ENTER)
    assert (c.paused, c.steps) == (True, 2)
    c.press(KEY_SPACE)
    assert not c.paused
    c.press(KEY_EQUAL)
    c.press(KEY_EQUAL)
    c.press(KEY_MINUS)
    assert c.speed == 2.0
    c.press(KEY_DOWN)
    assert c.selected == 2  # wraps around
    c.press(KEY_UP)
    c.press(KEY_UP)
    assert c.selected == 1


def test_hud_names_time_speed_tasks_and_robot():
    sim, _ = _sim(ticks=5)
    titles, values = hud_text(sim, 20.0, Controls(n=3, speed=4.0, selected=2), rtf=3.9)
    assert titles.splitlines() == ["Time", "Speed", "Tasks", "Robot", "Keys"]
    time_, speed, tasks, robot = values.splitlines()[:4]
    assert time_ == "0.5 / 20 s"
    assert speed == "x4  (now x3.90)"
    assert tasks == f"0 done, {len(task_sources(sim))} open"
    assert robot == "2 of 3"
    paused = hud_text(sim, 20.0, Controls(n=3, paused=True), rtf=None)[1].splitlines()[1]
    assert paused == "paused"


def test_view_without_display_exits_2_pointing_to_video_and_rerun(monkeypatch, capsys):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    if sys.platform in ("darwin", "win32"):
        pytest.skip("a display is assumed on macOS and Windows")
    assert main(["view", "--set", "run.duration=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("error: ")
    assert "display" in err[0] and "--video" in err[0] and "--rerun" in err[0]


def _screen(fbdir: Path) -> np.ndarray | None:
    """The virtual screen (height, width, 3) uint8 from Xvfb's XWD frame-buffer file."""
    try:
        raw = (fbdir / "Xvfb_screen0").read_bytes()
    except OSError:
        return None
    head = struct.unpack(">25I", raw[:100])
    header, width, height, line, colours = head[0], head[4], head[5], head[12], head[19]
    start = header + 12 * colours
    px = np.frombuffer(raw[start : start + line * height], np.uint8)
    if px.size < line * height:
        return None
    return px.reshape(height, line)[:, : 4 * width].reshape(height, width, 4)[..., 2::-1]


def _blue(img: np.ndarray) -> int:
    """How many pixels are blue or light blue, as the lit rings of primary type 0 are: nothing
    else in a short run is (terrain green, tasks yellow, states grey, orange and green)."""
    r, g, b = (img[..., k].astype(int) for k in range(3))
    return int(((b > r + 80) & (b >= g)).sum())


@pytest.mark.skipif(
    shutil.which("xvfb-run") is None,
    reason="xvfb-run is missing (Debian: apt-get install xvfb); the real viewer is not tested",
)
def test_view_opens_draws_steps_and_closes_cleanly_under_xvfb(tmp_path):
    """The real viewer in a virtual X server: while it runs, the screen shows the sensor
    rings (the overlay in the viewer's user scene) and the HUD; it ends with exit 0."""
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen(
        ["xvfb-run", "-a", "-s", f"-screen 0 1280x720x24 -fbdir {tmp_path}"]
        + [sys.executable, "-m", "mjswarm", "view", "--set", "run.duration=5"]
        + ["--set", "swarm.count=2", "--speed", "0.5"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    assert ROLE_RGBA[0][2] > ROLE_RGBA[0][1] + 0.2  # primary type 0 (both robots): blue rings
    seen_ring = seen_hud = 0
    while proc.poll() is None:
        img = _screen(tmp_path)
        if img is not None:
            seen_ring = max(seen_ring, _blue(img))
            hud = img[: img.shape[0] // 5, : img.shape[1] // 8]  # the top-left corner
            seen_hud = max(seen_hud, int((hud.min(axis=2) > 200).sum()))  # white text
        time.sleep(0.5)
    _, err = proc.communicate(timeout=240)
    assert proc.returncode == 0, err[-2000:]
    assert "ok: 5.0 s simulated" in err and "50 ticks" in err
    assert seen_ring > 100, "no sensor ring was drawn"
    assert seen_hud > 50, "no HUD text was drawn"


def test_view_with_a_display_that_is_not_there_exits_2(monkeypatch, capsys):
    if sys.platform in ("darwin", "win32"):
        pytest.skip("X11 displays only")
    monkeypatch.setenv("DISPLAY", ":1917")  # no X server there
    assert main(["view", "--set", "run.duration=1"]) == 2
    err = [ln for ln in capsys.readouterr().err.splitlines() if ln.strip()]
    assert len(err) == 1 and err[0].startswith("error: cannot open a window on DISPLAY=':1917'")
    assert "--video" in err[0]
