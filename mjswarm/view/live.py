"""``mjswarm view``: watch a run live in MuJoCo's interactive viewer.

The viewer is MuJoCo's passive viewer (``mujoco.viewer.launch_passive``): this process steps
the whole simulation (:meth:`mjswarm.sim.Simulation.step`: sensors, brains, auction,
communication, faults, tasks) and the viewer draws the world plus the overlay of
:mod:`mjswarm.view.overlay` in its user scene, and a HUD (simulated time, speed and the real-time
factor achieved, tasks done and open, the selected robot, the keys).

Pacing: ``speed`` simulated seconds per wall second (1 = real time; 0 = as fast as the machine
steps; a simulation that falls more than ``MAX_LAG`` s of wall time behind its pace, on a slow
machine, goes on from where it is rather than sprinting to catch up). The viewer is synchronised at most ``SYNC_HZ`` times per wall second. The HUD is
rewritten every ``HUD_EVERY`` s by a helper thread (:class:`_Hud`): mujoco 4.0.1's
``set_texts`` waits for the next rendered frame (over a second with a software renderer), so
calling it from the stepping loop would tie the simulation to the frame rate.

Keys (:class:`Controls`): Space pause/resume, Enter one control tick while paused, ``+``/``-``
double/halve the speed, Up/Down select the next/previous robot (its force arrows are drawn).
MuJoCo's own keys and mouse (camera, F1 help, Tab panels) keep working.
"""

from __future__ import annotations

import os
import queue
import sys
import threading
import time
import warnings
from dataclasses import dataclass
from typing import TYPE_CHECKING

from mjswarm.dynamics import Unstable
from mjswarm.record.run_log import task_sources, tasks_completed
from mjswarm.view.overlay import OverlayStyle, build_overlay, draw

if TYPE_CHECKING:
    from mjswarm.sim import Simulation

SYNC_HZ = 60.0  # at most this many viewer updates per wall second
HUD_EVERY = 0.5  # s of wall time between HUD rewrites
OPEN_TIMEOUT = 60.0  # s to wait for the viewer's window before giving up
MAX_SPEED = 1024.0
MAX_LAG = 0.5  # s of wall time the simulation may fall behind its pace before the pace resets
KEYS_HELP = "Space pause   Enter step   +/- speed   Up/Down robot"

# GLFW key codes (the viewer's key_callback receives them)
KEY_SPACE, KEY_ENTER, KEY_KP_ENTER = 32, 257, 335
KEY_EQUAL, KEY_MINUS, KEY_KP_ADD, KEY_KP_SUBTRACT = 61, 45, 334, 333
KEY_UP, KEY_DOWN = 265, 264


class ViewError(RuntimeError):
    """The live view cannot open here (no display, no window); the message says what to do."""


def display_problem() -> str | None:
    """None when a window can open here, else why not (one line, with the alternatives)."""
    alternatives = "record the run instead: mjswarm run --video FILE.mp4 or --rerun FILE.rrd"
    if sys.platform == "darwin":
        if "mjpython" not in os.path.basename(sys.executable) and not os.environ.get(
            "MJPYTHON_BIN"
        ):
            return f"mjswarm view needs mjpython on macOS (mjpython -m mjswarm view); or {alternatives}"
        return None
    if sys.platform == "win32":
        return None
    if not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
        return (
            "mjswarm view needs a display (DISPLAY is not set; on a server try xvfb-run); "
            f"or {alternatives}"
        )
    return None


def window_problem() -> str | None:
    """:func:`display_problem`, then whether GLFW can talk to that display; None when a window
    can open."""
    problem = display_problem()
    if problem:
        return problem
    import glfw

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        ok = glfw.init()
    if ok:
        return None
    detail = str(caught[-1].message) if caught else "GLFW init failed"
    return (
        f"cannot open a window on DISPLAY={os.environ.get('DISPLAY', '')!r} ({detail}); record "
        "the run instead: mjswarm run --video FILE.mp4 or --rerun FILE.rrd"
    )


@dataclass
class Controls:
    """What the keys set: ``paused``, ``speed`` (simulated s per wall s, 0 = as fast as
    possible), ``selected`` robot, ``steps`` single ticks asked for while paused."""

    n: int
    speed: float = 1.0
    paused: bool = False
    selected: int = 0
    steps: int = 0

    def press(self, key: int) -> None:
        """Apply one key (a GLFW key code); other keys are the viewer's own."""
        if key == KEY_SPACE:
            self.paused = not self.paused
        elif key in (KEY_ENTER, KEY_KP_ENTER):
            if self.paused:
                self.steps += 1
        elif key in (KEY_EQUAL, KEY_KP_ADD):
            self.speed = min(MAX_SPEED, self.speed * 2.0) if self.speed > 0 else 0.0
        elif key in (KEY_MINUS, KEY_KP_SUBTRACT):
            self.speed = self.speed / 2.0 if self.speed > 0 else MAX_SPEED
        elif key == KEY_UP and self.n:
            self.selected = (self.selected + 1) % self.n
        elif key == KEY_DOWN and self.n:
            self.selected = (self.selected - 1) % self.n


def hud_text(
    sim: Simulation, duration: float, controls: Controls, rtf: float | None
) -> tuple[str, str]:
    """The HUD's two columns (titles, values): time, speed, tasks, selected robot, keys."""
    if controls.paused:
        speed = "paused"
    else:
        target = "max" if controls.speed <= 0 else f"x{controls.speed:g}"
        speed = f"{target}  (now x{rtf:.2f})" if rtf is not None else target
    done = tasks_completed(sim)
    tasks = "none" if done is None else f"{int(done.sum())} done, {len(task_sources(sim))} open"
    titles = "Time\nSpeed\nTasks\nRobot\nKeys"
    values = "\n".join(
        (
            f"{sim.time:.1f} / {duration:g} s",
            speed,
            tasks,
            f"{controls.selected} of {sim.n}",
            KEYS_HELP,
        )
    )
    return titles, values


def _top_camera(cam, sim: Simulation) -> None:
    """Look at the region's centre from above and the south, the whole region in view."""
    size = sim.scenario.world.size
    terrain = sim.world.terrain
    cam.lookat[:] = (size / 2.0, size / 2.0, 0.5 * (terrain.zmin + terrain.zmax))
    cam.distance = 1.6 * size
    cam.elevation, cam.azimuth = -70.0, 90.0


@dataclass
class ViewResult:
    """How the live view ended: ``status`` "ok" (duration reached), "closed" (window closed
    first), "unstable" or "interrupted" (Ctrl-C); ``ticks`` stepped; simulated and wall time (s)."""

    status: str
    reason: str | None
    ticks: int
    sim_time: float
    wall_time: float


def _open(sim: Simulation, keys: queue.SimpleQueue):
    """The passive viewer's handle, opened in a helper thread so a window that never opens
    (a broken GL stack) is an error after OPEN_TIMEOUT s, not a hang."""
    import mujoco.viewer

    box: list = []

    def launch() -> None:
        try:
            box.append(
                mujoco.viewer.launch_passive(
                    sim.model,
                    sim.data,
                    key_callback=keys.put,
                    show_left_ui=False,
                    show_right_ui=False,
                )
            )
        except Exception as err:  # GLFW and MuJoCo raise their own types
            box.append(err)

    opener = threading.Thread(target=launch, daemon=True)
    opener.start()
    opener.join(OPEN_TIMEOUT)
    if not box:
        raise ViewError(f"the viewer window did not open within {OPEN_TIMEOUT:g} s")
    if isinstance(box[0], Exception):
        raise ViewError(f"the viewer could not open: {box[0]}")
    return box[0]


def run_live(
    sim: Simulation,
    duration: float,
    speed: float = 1.0,
    selected: int = 0,
    style: OverlayStyle | None = None,
) -> ViewResult:
    """Open the viewer, step ``sim`` for ``duration`` s at ``speed`` (see the module doc) until
    the duration is reached or the window is closed, then close the viewer. Raises ViewError
    when no window can open."""
    problem = window_problem()
    if problem:
        raise ViewError(problem)
    style = style or OverlayStyle.for_world(sim.scenario.world.size, sim.n)
    controls = Controls(sim.n, speed=speed, selected=min(max(selected, 0), max(sim.n - 1, 0)))
    keys: queue.SimpleQueue = queue.SimpleQueue()
    handle = _open(sim, keys)
    ticks = int(round(duration / sim.dt))
    outputs: list = []
    status, reason = "ok", None
    t0 = time.perf_counter()
    hud = _Hud(handle)
    try:
        with handle.lock():
            _top_camera(handle.cam, sim)
        loop = _Loop(sim, handle, controls, style, duration, hud)
        hud.start()
        loop.show(outputs, force_hud=True)
        while sim.tick < ticks:
            if not handle.is_running():
                status = "closed"
                break
            while not keys.empty():
                loop.key(keys.get())
            if not loop.due():
                time.sleep(0.002)
                continue
            outputs = sim.step().outputs
            if controls.paused and controls.steps:
                controls.steps -= 1
            loop.show(outputs)
    except Unstable as err:
        status, reason = "unstable", err.reason
    except KeyboardInterrupt:
        status, reason = "interrupted", f"interrupted at t={sim.time:.1f} s"
    finally:
        hud.stop()
        handle.close()
    return ViewResult(status, reason, sim.tick, sim.time, time.perf_counter() - t0)


class _Loop:
    """Pacing, viewer updates and the HUD of :func:`run_live`."""

    def __init__(
        self, sim, handle, controls: Controls, style: OverlayStyle, duration: float, hud: _Hud
    ):
        self.sim, self.handle, self.controls, self.style = sim, handle, controls, style
        self.duration, self.hud = duration, hud
        self.outputs: list = []
        self._anchor = (time.perf_counter(), sim.time)  # (wall, sim) pacing reference
        self._last_sync = self._last_hud = -1e9
        self._rate = [(time.perf_counter(), sim.time)]  # samples for the real-time factor

    def key(self, key: int) -> None:
        before = (self.controls.paused, self.controls.speed)
        self.controls.press(key)
        if (self.controls.paused, self.controls.speed) != before:
            self._anchor = (time.perf_counter(), self.sim.time)
        self.show(self.outputs, force_hud=True)

    def due(self) -> bool:
        """True when the next tick should be stepped now."""
        c = self.controls
        if c.paused:
            if c.steps == 0:
                self.show(self.outputs)  # keep the window (and HUD) responsive while paused
            return c.steps > 0
        if c.speed <= 0:
            return True
        now = time.perf_counter()
        wall0, sim0 = self._anchor
        target = sim0 + c.speed * (now - wall0)
        if target - self.sim.time > c.speed * MAX_LAG:  # fell behind: no sprint to catch up
            self._anchor = (now, self.sim.time)
        return self.sim.time + self.sim.dt <= target + 1e-9

    def show(self, outputs: list, force_hud: bool = False) -> None:
        self.outputs = outputs
        now = time.perf_counter()
        if force_hud or now - self._last_sync >= 1.0 / SYNC_HZ:
            self._last_sync = now
            geoms = build_overlay(self.sim, outputs, self.controls.selected, self.style)
            with self.handle.lock():
                draw(self.handle.user_scn, geoms)
            self.handle.sync()
        if force_hud or now - self._last_hud >= HUD_EVERY:
            self._last_hud = now
            self.hud.text = hud_text(self.sim, self.duration, self.controls, self._rtf(now))

    def _rtf(self, now: float) -> float | None:
        """Simulated s per wall s over the last ~2 s of wall time."""
        self._rate.append((now, self.sim.time))
        while len(self._rate) > 2 and now - self._rate[0][0] > 2.0:
            self._rate.pop(0)
        (w0, s0), (w1, s1) = self._rate[0], self._rate[-1]
        return (s1 - s0) / (w1 - w0) if w1 - w0 > 0.2 else None


class _Hud(threading.Thread):
    """Writes the latest ``text`` (titles, values) into the viewer's top-left corner every
    ``HUD_EVERY`` s, off the stepping loop (see the module doc)."""

    def __init__(self, handle) -> None:
        super().__init__(name="mjswarm-hud", daemon=True)
        self.handle = handle
        self.text: tuple[str, str] | None = None
        self._halt = threading.Event()

    def run(self) -> None:
        shown = None
        while not self._halt.is_set():
            text = self.text
            if text is not None and text != shown and self.handle.is_running():
                self.handle.set_texts((None, None, *text))
                shown = text
            self._halt.wait(HUD_EVERY)

    def stop(self, timeout: float = 10.0) -> None:
        """Stop and wait (at most ``timeout`` s) for a ``set_texts`` in progress, so the
        viewer is not closed under it."""
        self._halt.set()
        if self.is_alive():
            self.join(timeout)
