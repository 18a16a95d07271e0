"""Offscreen video: CPU (Mesa EGL) rendering to an H.264 MP4 with the expected frames, state
colours in the scene, camera orientation, and clear errors."""

from __future__ import annotations

import os
import subprocess
import sys

import imageio_ffmpeg
import numpy as np
import pytest

from mjswarm.record.video import (
    CameraSpec,
    SceneRenderer,
    VideoError,
    VideoRecorder,
    frame_stride,
    parse_camera,
    parse_size,
)
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand

SMALL = ["world.size=20", "world.obstacles.walls=false", "tasks.specs=[]", "swarm.count=2"]


class Forward:
    def step(self, perception, inbox=()):
        return ControlOutput(WheelCommand(10.0, 10.0))


def _decode(path) -> list[np.ndarray]:
    frames = imageio_ffmpeg.read_frames(str(path))
    meta = next(frames)
    w, h = meta["size"]
    assert meta["codec"] == "h264"
    return [np.frombuffer(f, dtype=np.uint8).reshape(h, w, 3) for f in frames]


def test_two_seconds_decode_to_the_expected_number_of_nonblank_frames(tmp_path):
    scenario = default_scenario(["swarm.count=2", "swarm.start_yaw=0.0", "run.duration=2"])
    path = tmp_path / "run.mp4"
    video = VideoRecorder(path, fps=10, size=(160, 120), camera=CameraSpec("top"), speed=1.0)
    sim = Simulation(scenario, controller_factory=lambda i, s, d, r: Forward(), recorders=[video])
    assert sim.run().status == "ok"
    frames = _decode(path)
    assert len(frames) == video.frames == 21  # the start and one per 0.1 s tick
    assert all(f.std() > 10 and f.mean() > 20 for f in frames)  # not blank
    moved = np.abs(frames[-1].astype(int) - frames[0].astype(int)).sum(axis=2) > 30
    assert moved.sum() > 20  # the robots' range discs moved ~5 m to +x


def test_top_view_shows_state_colours_with_x_right_and_y_up():
    sim = Simulation(
        default_scenario(
            [*SMALL, "swarm.start=fixed", "swarm.positions=[[5.0, 15.0], [15.0, 5.0]]"]
        )
    )
    renderer = SceneRenderer(sim, (320, 240), CameraSpec("top"), hud=False)  # no legend swatches
    outputs = [ControlOutput(WheelCommand(0, 0), role="manager"), ControlOutput(WheelCommand(0, 0))]
    sim.faulty = np.array([False, True])  # the fault schedule's mask (robot 1 faulty)
    img = renderer.render(sim, outputs).astype(int)
    r, g, b = img[..., 0], img[..., 1], img[..., 2]
    orange = (r > 180) & (g > 90) & (g < 170) & (b < 80)
    red = (r > 150) & (g < 60) & (b < 60)
    assert orange.sum() > 20 and red.sum() > 20
    (oy, ox), (ry, rx) = np.argwhere(orange).mean(axis=0), np.argwhere(red).mean(axis=0)
    assert (
        ox < 160 < rx and oy < 120 < ry
    )  # manager at (5, 15): upper left; faulty at (15, 5): lower right
    sim.faulty = None
    plain = renderer.render(sim, [ControlOutput(WheelCommand(0, 0))] * 2).astype(int)
    r, g, b = plain[..., 0], plain[..., 1], plain[..., 2]
    assert not (
        ((r > 180) & (g > 90) & (g < 170) & (b < 80)) | ((r > 150) & (g < 60) & (b < 60))
    ).any()
    renderer.close()


def test_track_camera_follows_its_robot():
    sim = Simulation(
        default_scenario(
            [*SMALL, "swarm.start=fixed", "swarm.positions=[[5.0, 10.0], [15.0, 10.0]]"]
        )
    )
    for robot in (0, 1):
        renderer = SceneRenderer(sim, (64, 48), CameraSpec("track", robot))
        renderer.render(sim, [])
        np.testing.assert_allclose(
            renderer.cam.lookat[:2], sim.data.xpos[sim.backend.body[robot]][:2], atol=0.05
        )
        renderer.close()


def test_bad_size_camera_and_robot_are_clear_errors():
    assert parse_size("640x480") == (640, 480)
    assert (
        parse_camera("track:3") == CameraSpec("track", 3) and parse_camera("orbit").kind == "orbit"
    )
    assert parse_camera("follow:2") == CameraSpec("follow", 2)
    for bad in ("641x480", "big", "8x8"):
        with pytest.raises(ValueError):
            parse_size(bad)
    for bad in ("side", "track:x", "track:-1", "follow", "follow:-2"):
        with pytest.raises(ValueError):
            parse_camera(bad)
    sim = Simulation(default_scenario(SMALL))
    with pytest.raises(VideoError, match="offscreen buffer 1920x1080"):
        SceneRenderer(sim, (3840, 2160))
    with pytest.raises(VideoError, match="track:5"):
        SceneRenderer(sim, (64, 48), CameraSpec("track", 5))
    with pytest.raises(VideoError, match="follow:2"):
        SceneRenderer(sim, (64, 48), CameraSpec("follow", 2))


def test_frames_are_taken_every_k_ticks_for_the_chosen_speed():
    assert frame_stride(0.1, 30, 10) == 3  # 10 sim-s per video-s at 30 fps and 10 Hz ticks
    assert frame_stride(0.1, 10, 1) == 1
    assert frame_stride(0.1, 30, 1) == 1  # never faster than one frame per tick
    assert frame_stride(0.05, 25, 60) == 48


def test_cli_video_falls_back_from_a_broken_gl_backend(tmp_path):
    out = tmp_path / "v.mp4"
    env = {**os.environ, "MUJOCO_GL": "not-a-backend"}
    args = ["run", "--duration", "1", "--quiet", "--out", str(tmp_path / "run"), "--video", str(out),
            "--video-size", "64x48", "--video-fps", "10", "--video-speed", "1", "--camera", "track:0"]  # fmt: skip
    proc = subprocess.run([sys.executable, "-m", "mjswarm.cli", *args], env=env, capture_output=True, text=True,
                          timeout=120)  # fmt: skip
    assert proc.returncode == 0, proc.stderr
    assert "MUJOCO_GL=not-a-backend failed; using egl" in proc.stderr
    assert len(_decode(out)) == 11


# Five robots spread over the default 100 m region, one in each state and a second manager.
SPREAD = ["swarm.start=fixed", "swarm.positions=[[20.0, 20.0], [80.0, 25.0], [50.0, 50.0], [25.0, 80.0], [75.0, 78.0]]"]  # fmt: skip
ROLES = ["manager", "worker", "free", "free", "manager"]
# Which channel dominates a state's lit colour (STATE_RGBA), as a test on a pixel (r, g, b).
LOOKS = {
    "manager": lambda r, g, b: r > g + 40 and g > b + 40,  # orange
    "worker": lambda r, g, b: g > r + 40 and g > b + 30,  # green
    "faulty": lambda r, g, b: r > g + 60 and r > b + 60,  # red
    "free": lambda r, g, b: b > r + 5 and b >= g,  # bluish grey (the ground is yellow-green)
}


def test_hd_frame_of_the_default_scenario_shows_every_robot_its_id_and_the_clock():
    from mjswarm.record.colors import robot_rgb

    sim = Simulation(default_scenario(SPREAD))
    sim.faulty = np.array([False, False, False, True, False])  # robot 3 faulty
    outputs = [ControlOutput(WheelCommand(0, 0), role=r) for r in ROLES]
    renderer = SceneRenderer(sim, (1280, 720), CameraSpec("top"), speed=10.0)
    img = renderer.render(sim, outputs).astype(int)
    plain = SceneRenderer(sim, (1280, 720), CameraSpec("top"), hud=False).render(sim, outputs)
    states = [t.state for t in renderer.tags]
    assert states == ["manager", "worker", "free", "faulty", "manager"]
    for tag in renderer.tags:
        x, y = (int(round(v)) for v in tag.pixel)
        assert tag.radius_px >= 8  # a marker, not a 3-pixel robot
        patch = plain[y - 3 : y + 4, x - 3 : x + 4].reshape(-1, 3).astype(int)
        looks = LOOKS[tag.state]
        assert sum(looks(*p) for p in patch) >= 0.6 * len(patch), (tag, patch.mean(axis=0))
        # its id tag (filled with the robot's colour) lies within ~6 marker radii
        near = img[max(0, y - 80) : y + 80, max(0, x - 80) : x + 80]
        ident = np.all(np.abs(near - np.array(robot_rgb(tag.robot))) <= 25, axis=2)
        assert ident.sum() >= 60, tag
    # the HUD: a dark panel with bright text at the top left (the clock) that the plain frame lacks
    panel, bare = img[20:130, 20:250], plain[20:130, 20:250].astype(int)
    assert np.abs(panel - bare).sum(axis=2).mean() > 30
    assert (panel.min(axis=2) > 220).sum() > 400  # white clock digits
    renderer.close()


def test_id_tags_of_clustered_robots_do_not_cover_each_other():
    from PIL import Image, ImageDraw

    from mjswarm.record.hud import RobotTag, _font, _overlaps, _place_tags

    d = ImageDraw.Draw(Image.new("RGB", (1280, 720)))
    robots = tuple(
        RobotTag(i, "free", (640 + 9 * (i % 3), 360 + 9 * (i // 3)), 9.0) for i in range(5)
    )
    placed = _place_tags(d, robots, _font(17, bold=True), 1.0, (1280, 720))
    rects = [rect for _, rect, _ in placed]
    assert len(rects) == 5
    assert not any(_overlaps(a, b) for i, a in enumerate(rects) for b in rects[i + 1 :])
    for r, rect, leader in placed:
        assert leader[0] == r.pixel  # each tag points at its own marker
        cx, cy = (rect[0] + rect[2]) / 2, (rect[1] + rect[3]) / 2
        assert np.hypot(cx - r.pixel[0], cy - r.pixel[1]) < 120


def test_follow_camera_turns_towards_its_robots_heading():
    sim = Simulation(default_scenario([*SMALL, "swarm.start=fixed", "swarm.positions=[[5.0, 10.0], [15.0, 10.0]]", "swarm.start_yaw=60.0"]))  # fmt: skip
    renderer = SceneRenderer(sim, (64, 48), CameraSpec("follow", 1), hud=False)
    renderer.cam.azimuth = 0.0
    turns = []
    for _ in range(30):
        renderer.render(sim, [])
        turns.append(renderer.cam.azimuth)
    np.testing.assert_allclose(
        renderer.cam.lookat[:2], sim.data.xpos[sim.backend.body[1]][:2], atol=0.05
    )
    assert np.all(np.diff(turns) > 0) and turns[-1] == pytest.approx(
        np.degrees(sim.backend.state().yaw[1]), abs=2.0
    )
    renderer.close()
