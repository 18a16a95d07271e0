"""Offscreen video of a run (``mjswarm run ... --video FILE.mp4``): H.264 MP4 through
imageio-ffmpeg, rendered by MuJoCo without a display.

Rendering goes through ``MUJOCO_GL=egl`` (Mesa EGL works on a CPU), falling back to osmesa
where EGL is missing; :func:`prepare_gl` picks the backend before mujoco is first imported
(MuJoCo reads ``MUJOCO_GL`` once, at import), so this module imports mujoco (and dm_control,
which imports it) only when a renderer is made. Nothing is rendered unless a :class:`VideoRecorder` is attached: the physics
loop pays no rendering cost otherwise.

A frame is rendered every ``k = round(speed / (fps · dt))`` control ticks (at least 1), so the
video plays ``k · dt · fps`` simulated seconds per second. Cameras: ``top`` (straight down, the
region filling the frame's height, +x right, +y up), ``track:ID`` (looks at robot ID from a
fixed direction), ``follow:ID`` (a chase camera behind robot ID, turning with its heading) and
``orbit`` (circles the region once every ``ORBIT_PERIOD`` s of video). The scene gets the
overlays of :mod:`mjswarm.record.overlays` (state colours, screen-sized robot markers, sensor
rings on the terrain, task sources, communication links, light that shows relief) under the
model's sky, and each frame the HUD of :mod:`mjswarm.record.hud` (clock, tasks, legend, robot
ids).
"""

from __future__ import annotations

import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from mjswarm.record.hud import HudInfo, RobotTag, draw_hud
from mjswarm.record.run_log import robot_states

if TYPE_CHECKING:
    from mjswarm.run_records import RunResult, TickRecord
    from mjswarm.sim import Simulation

GL_BACKENDS = ("egl", "osmesa")
ORBIT_PERIOD = 20.0  # s of video per revolution of the orbit camera
FOLLOW_TURN = 0.15  # fraction of the heading change a follow camera turns per frame (smoothing)
_PROBE = (
    "import mujoco\n"
    "m = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size=\"1\"/></worldbody></mujoco>')\n"
    "r = mujoco.Renderer(m, 16, 16)\n"
    "r.update_scene(mujoco.MjData(m))\n"
    "assert r.render().shape == (16, 16, 3)\n"
)


class VideoError(RuntimeError):
    """Video cannot be made here (no OpenGL backend, a size the model cannot render, ...)."""


def _probe(backend: str, timeout: float) -> str | None:
    """None when MuJoCo renders offscreen with ``MUJOCO_GL=backend``, else the error's last line."""
    env = {k: v for k, v in os.environ.items() if k != "PYOPENGL_PLATFORM"}
    env["MUJOCO_GL"] = backend
    try:
        proc = subprocess.run(
            [sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return f"no answer in {timeout:g} s"
    if proc.returncode == 0:
        return None
    lines = proc.stderr.strip().splitlines()
    return lines[-1] if lines else f"exit status {proc.returncode}"


def prepare_gl(timeout: float = 60.0) -> str:
    """Choose the offscreen OpenGL backend and set ``MUJOCO_GL`` (before mujoco is imported).

    Tries the current ``MUJOCO_GL`` (mjswarm defaults it to egl), then egl, then osmesa, each in
    a short subprocess; raises VideoError naming what failed when none works. Once mujoco is
    imported the backend is fixed, and it is returned as it is.
    """
    current = os.environ.get("MUJOCO_GL", "").strip().lower() or "egl"
    if "mujoco" in sys.modules:
        return current
    failures = []
    for backend in dict.fromkeys((current, *GL_BACKENDS)):
        err = _probe(backend, timeout)
        if err is None:
            os.environ["MUJOCO_GL"] = backend
            if backend != current:
                print(
                    f"note: offscreen rendering with MUJOCO_GL={current} failed; using {backend}",
                    file=sys.stderr,
                )
            return backend
        failures.append(f"MUJOCO_GL={backend}: {err}")
    raise VideoError(
        "no offscreen OpenGL backend works (" + "; ".join(failures) + "). Install Mesa EGL "
        "(libegl1 + libgl1-mesa-dri) or OSMesa (libosmesa6), or set MUJOCO_GL to one that works"
    )


def loaded_gl_backend() -> str:
    """The OpenGL backend the imported mujoco uses ("egl", "osmesa", "glfw", ...)."""
    from mujoco.rendering.classic import gl_context

    cls = getattr(gl_context, "GLContext", None)
    return cls.__module__.rsplit(".", 1)[-1] if cls is not None else "none"


@dataclass(frozen=True)
class CameraSpec:
    """A camera: ``top``, ``track`` / ``follow`` (robot ``robot``) or ``orbit``."""

    kind: Literal["top", "track", "follow", "orbit"] = "top"
    robot: int = 0


def parse_camera(text: str) -> CameraSpec:
    """``top``, ``orbit``, ``track:ID`` or ``follow:ID`` → CameraSpec; ValueError otherwise."""
    text = text.strip().lower()
    if text in ("top", "orbit"):
        return CameraSpec(text)  # type: ignore[arg-type]
    kind, _, rest = text.partition(":")
    if kind in ("track", "follow"):
        try:
            robot = int(rest)
        except ValueError:
            robot = -1
        if robot >= 0:
            return CameraSpec(kind, robot)  # type: ignore[arg-type]
    raise ValueError(f"expected top, orbit, track:ID or follow:ID (a robot id >= 0), got {text!r}")


def parse_size(text: str) -> tuple[int, int]:
    """``WxH`` in pixels (both even, for H.264's 4:2:0 chroma) → (width, height); ValueError otherwise."""
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"expected WxH in pixels, e.g. 960x540, got {text!r}") from None
    if w < 16 or h < 16 or w % 2 or h % 2:
        raise ValueError(f"expected an even width and height of at least 16 pixels, got {w}x{h}")
    return w, h


def parse_positive(text: str) -> float:
    """A number > 0 (frame rate, speed); ValueError otherwise."""
    value = float(text)
    if not value > 0 or not math.isfinite(value):
        raise ValueError(f"expected a number > 0, got {text!r}")
    return value


def frame_stride(dt: float, fps: float, speed: float) -> int:
    """Control ticks between frames for ``speed`` simulated s per video s at ``fps``."""
    return max(1, round(speed / (fps * dt)))


class SceneRenderer:
    """Renders a simulation's current state offscreen from one camera, with the overlays.

    ``size`` (width, height) px must fit the model's offscreen buffer; ``shadows`` are off by
    default (they cost ~5x per frame on a CPU, Mesa llvmpipe); ``hud`` draws the HUD, showing
    ``speed`` (simulated s per video s) when given. Raises VideoError when the model or the GL
    backend cannot render.
    """

    def __init__(
        self,
        sim: Simulation,
        size: tuple[int, int],
        camera: CameraSpec = CameraSpec(),
        shadows: bool = False,
        hud: bool = True,
        speed: float | None = None,
    ) -> None:
        import mujoco  # only after prepare_gl chose MUJOCO_GL

        from mjswarm.record.overlays import Overlays  # lazy: mujoco, after prepare_gl

        self._mj = mujoco
        self.hud, self.speed = hud, speed
        self.width, self.height = size
        self.camera = camera
        m = sim.model
        off_w, off_h = m.vis.global_.offwidth, m.vis.global_.offheight
        if self.width > off_w or self.height > off_h:
            raise VideoError(
                f"video size {self.width}x{self.height} exceeds the model's offscreen buffer "
                f"{off_w}x{off_h} (<visual><global offwidth offheight>)"
            )
        if camera.kind in ("track", "follow") and not 0 <= camera.robot < sim.n:
            raise VideoError(
                f"camera {camera.kind}:{camera.robot}: expected a robot id in [0, {sim.n - 1}]"
            )
        try:
            self._renderer = mujoco.Renderer(m, self.height, self.width)
        except Exception as err:  # the GL backends raise their own error types
            raise VideoError(
                f"offscreen rendering failed with the {loaded_gl_backend()} backend: {err}. Install Mesa "
                "EGL (libegl1) or OSMesa (libosmesa6) and set MUJOCO_GL=egl or osmesa before mujoco "
                "is imported"
            ) from err
        if not shadows:
            self._renderer.scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0
        self.cam = self._make_camera(sim)
        self.overlays = Overlays(sim, size)
        self._frame = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self.tags: tuple[RobotTag, ...] = ()  # the last frame's robots on screen (for the HUD)

    def _make_camera(self, sim: Simulation):
        mj = self._mj
        cam = mj.MjvCamera()
        size = sim.scenario.world.size
        terrain = sim.world.terrain
        half_fov = math.radians(sim.model.vis.global_.fovy) / 2.0
        aspect = min(1.0, self.width / self.height)
        ground = 0.5 * (terrain.zmin + terrain.zmax)
        if self.camera.kind == "track":
            cam.type = mj.mjtCamera.mjCAMERA_TRACKING
            cam.trackbodyid = int(sim.backend.body[self.camera.robot])
            cam.distance = max(6.0, 2.6 * sim.scenario.sensors.psr)
            cam.elevation, cam.azimuth = -45.0, 90.0
            return cam
        cam.type = mj.mjtCamera.mjCAMERA_FREE
        if self.camera.kind == "follow":  # behind the robot, looking along its heading
            cam.distance = max(6.0, 1.3 * sim.scenario.sensors.psr)
            cam.elevation = -25.0
            cam.lookat[:] = sim.data.xpos[sim.backend.body[self.camera.robot]]
            cam.azimuth = math.degrees(float(sim.backend.state().yaw[self.camera.robot]))
            return cam
        cam.lookat[:] = (size / 2.0, size / 2.0, ground)
        if self.camera.kind == "top":  # azimuth 90°, looking down: +x right, +y up in the image
            cam.elevation, cam.azimuth = -90.0, 90.0
            cam.distance = 0.515 * size / (math.tan(half_fov) * aspect) + (terrain.zmax - ground)
        else:  # the region (its diagonal as it turns) filling the frame's width and height
            cam.elevation, cam.azimuth = -35.0, 90.0
            wide = self.width / self.height
            fit_w = 0.68 * size / (math.tan(half_fov) * wide)
            fit_h = 0.68 * size * math.sin(math.radians(35.0)) / math.tan(half_fov)
            cam.distance = max(fit_w, fit_h) + 0.3 * size
        return cam

    def render(self, sim: Simulation, outputs: list) -> np.ndarray:
        """The current frame (height, width, 3) uint8 with the HUD; ``outputs`` give the robots'
        roles (without the HUD the array is reused by the next call)."""
        r = self._renderer
        if self.camera.kind == "follow":
            self._follow(sim)
        r.update_scene(sim.data, self.cam)
        states = robot_states(sim, outputs)
        self.overlays.add(sim, r.scene, states)
        frame = r.render(out=self._frame)
        self.tags = self._tags(r.scene, states)
        if not self.hud:
            return frame
        return draw_hud(frame, self.hud_info(sim))

    def hud_info(self, sim: Simulation) -> HudInfo:
        """What the HUD shows for the simulation's current state and the last frame's robots."""
        tasks = sim.tasks.summary()
        return HudInfo(
            scenario=sim.scenario.name,
            t=float(sim.time),
            speed=self.speed,
            tasks_done=int(tasks.get("completed_tasks", 0)),
            tasks_active=int(tasks.get("active", 0)),
            robots=self.tags,
            ring_rgba=self.overlays.ring_rgba[0],
        )

    def _tags(self, scn, states: list[str]) -> tuple[RobotTag, ...]:
        from mjswarm.record.overlays import project, screen_scale  # lazy: mujoco (see above)

        ov = self.overlays
        centers = ov.marker_center
        px, front = project(scn, centers, ov.fovy, (self.width, self.height))
        per_px = screen_scale(scn, centers, ov.fovy, self.height)
        return tuple(
            RobotTag(
                i,
                states[i],
                (float(px[i, 0]), float(px[i, 1])) if front[i] else None,
                float(ov.marker_radius[i] / per_px[i]) if ov.marker_radius[i] > 0 else 6.0,
            )  # fmt: skip
            for i in range(len(states))
        )

    def _follow(self, sim: Simulation) -> None:
        """Move the follow camera to its robot and turn it part of the way to its heading."""
        i = self.camera.robot
        self.cam.lookat[:] = sim.data.xpos[sim.backend.body[i]]
        want = math.degrees(float(sim.backend.state().yaw[i]))
        turn = (want - self.cam.azimuth + 180.0) % 360.0 - 180.0
        self.cam.azimuth = (self.cam.azimuth + FOLLOW_TURN * turn) % 360.0

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class VideoRecorder:
    """Recorder that renders every ``frame_stride`` ticks into an H.264 MP4 at ``path``.

    ``fps`` frames per second of video, ``size`` (width, height) px, ``camera`` a CameraSpec,
    ``speed`` simulated s per video s (rounded to whole ticks per frame), ``crf`` x264 quality
    (lower is better, 23 is x264's default), ``shadows`` see :class:`SceneRenderer`.
    """

    def __init__(
        self,
        path: Path | str,
        fps: float = 30.0,
        size: tuple[int, int] = (960, 540),
        camera: CameraSpec = CameraSpec(),
        speed: float = 10.0,
        crf: int = 23,
        shadows: bool = False,
    ) -> None:
        if fps <= 0 or speed <= 0:
            raise ValueError(f"expected fps > 0 and speed > 0, got fps={fps}, speed={speed}")
        self.path = Path(path)
        self.fps = fps
        self.size = size
        self.camera = camera
        self.speed = speed
        self.crf = crf
        self.shadows = shadows
        self.frames = 0
        self.played = speed  # simulated s per video s actually played (set by on_start)
        self._scene: SceneRenderer | None = None
        self._writer = None

    def on_start(self, sim: Simulation) -> None:
        import imageio_ffmpeg

        self._k = frame_stride(sim.dt, self.fps, self.speed)
        self.played = self._k * sim.dt * self.fps  # the speed-up whole ticks per frame give
        self._scene = SceneRenderer(sim, self.size, self.camera, self.shadows, speed=self.played)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._writer = imageio_ffmpeg.write_frames(
            str(self.path),
            self.size,
            fps=self.fps,
            codec="libx264",
            quality=None,
            macro_block_size=2,
            ffmpeg_log_level="error",
            output_params=["-crf", str(self.crf)],
        )
        self._writer.send(None)
        self._frame(sim, [])

    def on_tick(self, sim: Simulation, tick: TickRecord) -> None:
        if tick.tick % self._k == 0:
            self._frame(sim, tick.outputs)

    def on_end(self, sim: Simulation, result: RunResult) -> None:
        self.close()

    def _frame(self, sim: Simulation, outputs: list) -> None:
        if self.camera.kind == "orbit":
            self._scene.cam.azimuth = (
                90.0 + 360.0 * self.frames / (ORBIT_PERIOD * self.fps)
            ) % 360.0
        self._writer.send(self._scene.render(sim, outputs))
        self.frames += 1

    def close(self) -> None:
        """Finish the MP4 and free the renderer (safe to call twice)."""
        if self._writer is not None:
            self._writer.close()
            self._writer = None
        if self._scene is not None:
            self._scene.close()
            self._scene = None
