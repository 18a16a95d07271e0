"""Offscreen video of a run (``mjswarm run ... --video FILE.mp4``): H.264 MP4 through
imageio-ffmpeg, rendered by MuJoCo without a display.

Rendering goes through ``MUJOCO_GL=egl`` (Mesa EGL works on a CPU), falling back to osmesa
where EGL is missing; :func:`prepare_gl` picks the backend before mujoco is first imported
(MuJoCo reads ``MUJOCO_GL`` once, at import), so this module imports mujoco (and dm_control,
which imports it) only when a renderer is made. Nothing is rendered unless a :class:`VideoRecorder` is attached: the physics
loop pays no rendering cost otherwise.

A frame is rendered every ``k = round(speed / (fps · dt))`` control ticks (at least 1), so the
video plays ``k · dt · fps`` simulated seconds per second. Cameras: ``top`` (straight down over
the region, +x right, +y up), ``track:ID`` (follows robot ID) and ``orbit`` (circles the region
once every ``ORBIT_PERIOD`` s of video). Overlays are drawn into the scene: chassis coloured by
state (free, manager, worker, faulty), primary-sensor range discs coloured by primary type,
task markers coloured by state, and this tick's communication links.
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

from mjswarm.record.run_log import STATE_RGBA, TASK_RGBA, robot_states, task_sources

if TYPE_CHECKING:
    from mjswarm.sim import RunResult, Simulation, TickRecord

GL_BACKENDS = ("egl", "osmesa")
ORBIT_PERIOD = 20.0  # s of video per revolution of the orbit camera
RANGE_ALPHA = 0.18  # opacity of the primary-sensor range discs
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
    """A camera: ``top``, ``track`` (following robot ``robot``) or ``orbit``."""

    kind: Literal["top", "track", "orbit"] = "top"
    robot: int = 0


def parse_camera(text: str) -> CameraSpec:
    """``top``, ``orbit`` or ``track:ID`` → CameraSpec; ValueError otherwise."""
    text = text.strip().lower()
    if text in ("top", "orbit"):
        return CameraSpec(text)  # type: ignore[arg-type]
    if text.startswith("track:"):
        try:
            robot = int(text.split(":", 1)[1])
        except ValueError:
            robot = -1
        if robot >= 0:
            return CameraSpec("track", robot)
    raise ValueError(f"expected top, orbit or track:ID (a robot id >= 0), got {text!r}")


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
    default (they cost ~5x per frame on a CPU, Mesa llvmpipe). Raises VideoError when the model
    or the GL backend cannot render.
    """

    def __init__(
        self,
        sim: Simulation,
        size: tuple[int, int],
        camera: CameraSpec = CameraSpec(),
        shadows: bool = False,
    ) -> None:
        import mujoco

        from mjswarm.robot import ROLE_RGBA

        self._mj = mujoco
        self.width, self.height = size
        self.camera = camera
        m = sim.model
        off_w, off_h = m.vis.global_.offwidth, m.vis.global_.offheight
        if self.width > off_w or self.height > off_h:
            raise VideoError(
                f"video size {self.width}x{self.height} exceeds the model's offscreen buffer "
                f"{off_w}x{off_h} (<visual><global offwidth offheight>)"
            )
        if camera.kind == "track" and not 0 <= camera.robot < sim.n:
            raise VideoError(
                f"camera track:{camera.robot}: expected a robot id in [0, {sim.n - 1}]"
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
        self._chassis = {int(g): i for i, g in enumerate(sim.backend.chassis_geom)}
        self._psr = sim.scenario.sensors.psr
        self._range_rgba = [
            (*ROLE_RGBA[r.primary_type % len(ROLE_RGBA)][:3], RANGE_ALPHA) for r in sim.world.robots
        ]
        self._marker = 0.0 if camera.kind == "track" else max(0.4, sim.scenario.world.size / 120.0)
        self._frame = np.empty((self.height, self.width, 3), dtype=np.uint8)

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
        cam.lookat[:] = (size / 2.0, size / 2.0, ground)
        if self.camera.kind == "top":  # azimuth 90°, looking down: +x right, +y up in the image
            cam.elevation, cam.azimuth = -90.0, 90.0
            cam.distance = 0.54 * size / (math.tan(half_fov) * aspect) + (terrain.zmax - ground)
        else:
            cam.elevation, cam.azimuth = -35.0, 90.0
            cam.distance = 0.75 * size / (math.tan(half_fov) * aspect)
        return cam

    def render(self, sim: Simulation, outputs: list) -> np.ndarray:
        """The current frame (height, width, 3) uint8; ``outputs`` give the robots' roles (the
        array is reused by the next call)."""
        r = self._renderer
        r.update_scene(sim.data, self.cam)
        _tone_lights(r.scene)
        self._overlay(sim, r.scene, robot_states(sim, outputs))
        return r.render(out=self._frame)

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def _overlay(self, sim: Simulation, scn, states: list[str]) -> None:
        mj = self._mj
        obj_geom = int(mj.mjtObj.mjOBJ_GEOM)
        for g in range(scn.ngeom):
            geom = scn.geoms[g]
            if geom.objtype == obj_geom and geom.objid in self._chassis:
                geom.rgba[:] = STATE_RGBA[states[self._chassis[geom.objid]]]
                geom.specular = 0.0
        pos = sim.data.xpos[sim.backend.body]
        eye = np.eye(3).ravel()
        cyl = mj.mjtGeom.mjGEOM_CYLINDER
        for i in range(sim.n):
            x, y, z = pos[i]
            self._add(scn, cyl, (self._psr, 0.01, 0.0), (x, y, z - 0.08), eye, self._range_rgba[i])
            if self._marker > 0:
                self._add(
                    scn, cyl, (self._marker, 0.05, 0.0), (x, y, z + 0.6), eye, STATE_RGBA[states[i]]
                )
        task_r = max(0.5, self._marker)
        for src, state in task_sources(sim):
            x, y, z = (float(v) for v in src.position)
            self._add(scn, cyl, (task_r, 0.75, 0.0), (x, y, z + 0.75), eye, TASK_RGBA[state])
        lift = np.array([0.0, 0.0, 0.5])
        for a, b in getattr(sim, "comm_links", None) or ():
            if scn.ngeom >= scn.maxgeom:
                break
            g = scn.geoms[scn.ngeom]
            mj.mjv_initGeom(
                g,
                mj.mjtGeom.mjGEOM_LINE,
                np.zeros(3),
                np.zeros(3),
                eye,
                np.array([0.5, 0.8, 1.0, 0.9], dtype=np.float32),
            )
            mj.mjv_connector(g, mj.mjtGeom.mjGEOM_LINE, 2.0, pos[a] + lift, pos[b] + lift)
            scn.ngeom += 1

    def _add(self, scn, kind, size, pos, mat, rgba) -> None:
        if scn.ngeom >= scn.maxgeom:
            return
        geom = scn.geoms[scn.ngeom]
        self._mj.mjv_initGeom(
            geom,
            kind,
            np.asarray(size, dtype=float),
            np.asarray(pos, dtype=float),
            mat,
            np.asarray(rgba, dtype=np.float32),
        )
        geom.specular = 0.0  # keep the state colour readable under bright light
        scn.ngeom += 1


def _tone_lights(scn, total: float = 0.95) -> None:
    """Scale the scene's lights so ambient + diffuse sum to at most ``total``: the arena's
    headlight and sun together saturate colours seen from above, which hides state colours."""
    lit = sum(
        float(np.mean(scn.lights[k].ambient) + np.mean(scn.lights[k].diffuse))
        for k in range(scn.nlight)
    )
    if lit <= total:
        return
    f = total / lit
    for k in range(scn.nlight):
        light = scn.lights[k]
        light.ambient[:] = np.asarray(light.ambient) * f
        light.diffuse[:] = np.asarray(light.diffuse) * f
        light.specular[:] = np.asarray(light.specular) * f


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
        self._scene: SceneRenderer | None = None
        self._writer = None

    def on_start(self, sim: Simulation) -> None:
        import imageio_ffmpeg

        self._scene = SceneRenderer(sim, self.size, self.camera, self.shadows)
        self._k = frame_stride(sim.dt, self.fps, self.speed)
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
