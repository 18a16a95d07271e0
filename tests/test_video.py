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
    renderer = SceneRenderer(sim, (320, 240), CameraSpec("top"))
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
    for bad in ("641x480", "big", "8x8"):
        with pytest.raises(ValueError):
            parse_size(bad)
    for bad in ("side", "track:x", "track:-1"):
        with pytest.raises(ValueError):
            parse_camera(bad)
    sim = Simulation(default_scenario(SMALL))
    with pytest.raises(VideoError, match="offscreen buffer 1920x1080"):
        SceneRenderer(sim, (3840, 2160))
    with pytest.raises(VideoError, match="track:5"):
        SceneRenderer(sim, (64, 48), CameraSpec("track", 5))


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
