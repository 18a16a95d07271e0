"""Rerun recording: a verified .rrd holding the scenery, poses, sensing, forces, time series and
the auction log, reproducible for a seed."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from mjswarm.messages import (
    ReleaseCommandPacket,
    ReleaseReason,
    ReportStatus,
    TaskReportPacket,
    TaskRequestPacket,
    make_message,
)
from mjswarm.record.rerun import RerunRecorder, describe_message, recording_id
from mjswarm.record.run_log import STATE_RGBA
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand

RERUN = shutil.which("rerun") or str(Path(sys.executable).parent / "rerun")
# Two robots side by side at the centre facing +x; a box 4 m ahead is in obstacle-sensor range.
BASE = [
    "swarm.count=2",
    "swarm.start_yaw=0.0",
    "world.obstacles.walls=false",
    'world.obstacles.items=[{shape="box", position=[54.5, 50.0], size=[1.0, 6.0]}]',
]


def _trp(sender: int) -> TaskRequestPacket:
    return TaskRequestPacket(
        packet_id=11, own_id=sender, own_type=0, requested_type=0, requested_task_type=3,
        source_id=7, root_id=6, request_time=0.3, expiration_time=5.3, own_fitness=1.5,
        requested_fitness=0.0, own_position=(50.0, 50.0, 0.1), communication_range=50.0,
        task_position=(60.0, 50.0, 0.0),
    )  # fmt: skip


class Scripted:
    """Creeps forward; robot 0 is a manager that broadcasts one TRP on its 3rd tick. Reports a
    final force, two behavior forces, one activity and fitness trf = 0.1 · tick."""

    def __init__(self, robot_id: int) -> None:
        self.robot_id, self.k = robot_id, 0

    def step(self, perception, inbox=()):
        self.k += 1
        outbox = (make_message(_trp(0), 0, 1),) if self.robot_id == 0 and self.k == 3 else ()
        return ControlOutput(
            WheelCommand(2.0, 2.0), outbox=outbox, force=np.array([1.0, 0.0, 0.0]),
            behavior_forces={"obstacle_avoidance": np.array([-0.5, 0.2, 0.0]), "wander": np.array([0.3, 0.0, 0.0])},
            activity={"evaluator1": 1.0}, role="manager" if self.robot_id == 0 else "free",
            fitness={"trf": 0.1 * self.k},
        )  # fmt: skip


def _sim(overrides=(), controller=True) -> Simulation:
    scenario = default_scenario(BASE + list(overrides))
    factory = (lambda i, s, d, r: Scripted(i)) if controller else None
    return Simulation(scenario, controller_factory=factory)


def _rows(path: Path, entity: str, column: str) -> list[tuple[int, object]]:
    """(tick, value) of a column of an entity's temporal rows, in tick order."""
    out = []
    for chunk in RrdReader(path).stream().to_chunks():
        if chunk.entity_path != entity or chunk.is_static:
            continue
        rb = chunk.to_record_batch()
        if column in rb.schema.names:
            out.extend(
                zip(rb.column("tick").to_pylist(), rb.column(column).to_pylist(), strict=True)
            )
    return sorted(out, key=lambda r: r[0])


def _record(
    tmp_path: Path, name: str, overrides=(), duration: float = 2.0, **kw
) -> tuple[Path, Simulation]:
    path = tmp_path / name
    sim = _sim(overrides)
    rec = RerunRecorder(path, **kw)
    sim.recorders.append(rec)
    assert sim.run(duration).status == "ok"
    return path, sim


def test_recording_verifies_and_holds_every_expected_entity(tmp_path):
    path, sim = _record(tmp_path, "run.rrd")
    assert subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True).returncode == 0
    paths = set(RrdReader(path).store().schema().entity_paths())
    expected = {
        "/world/terrain", "/world/obstacles/boxes", "/world/region", "/world/robots/0",
        "/world/robots/0/chassis", "/world/robots/1/primary_range", "/world/trails/1",
        "/world/obstacle_hits", "/world/robots/0/forces/final",
        "/world/robots/1/forces/obstacle_avoidance", "/world/robots/1/forces/wander",
        "/robots/0/auction/sent", "/robots/1/auction/received", "/robots/0/speed", "/robots/1/energy", "/robots/0/fitness/trf",
        "/robots/0/activity/evaluator1", "/maps/coverage", "/swarm/coverage", "/events/auction",
        "/events/run",
    }  # fmt: skip
    assert expected <= paths, expected - paths
    assert {"/world/tasks", "/robots/0/tasks_completed", "/events/tasks"} <= paths  # Table 11 tasks


def test_recorded_poses_series_and_auction_match_the_run(tmp_path):
    path, sim = _record(tmp_path, "run.rrd")
    poses = _rows(path, "/world/robots/0", "Transform3D:translation")
    assert [t for t, _ in poses] == list(range(21))  # tick 0 (start) and one per tick
    body = sim.backend.body[0]
    np.testing.assert_allclose(poses[-1][1][0], sim.data.xpos[body], atol=1e-5)
    quat = _rows(path, "/world/robots/0", "Transform3D:quaternion")[-1][1][0]
    np.testing.assert_allclose(quat, sim.data.xquat[body][[1, 2, 3, 0]], atol=1e-6)  # wxyz → xyzw
    trf = _rows(path, "/robots/0/fitness/trf", "Scalars:scalars")
    assert len(trf) == 20 and trf[-1][1][0] == pytest.approx(2.0)
    speed = _rows(path, "/robots/1/speed", "Scalars:scalars")
    assert speed[-1][1][0] == pytest.approx(
        np.linalg.norm(sim.backend.state().velocity[1, :2]), rel=1e-6
    )
    auction = _rows(path, "/events/auction", "TextLog:text")
    assert len(auction) == 1 and auction[0][0] == 3
    assert (
        auction[0][1][0].startswith("TRP sent: robot 0 → all") and "source_id=7" in auction[0][1][0]
    )
    hits = _rows(path, "/world/obstacle_hits", "Points3D:positions")
    assert max(len(v) for _, v in hits) > 0  # the box ahead is seen
    assert all(4.0 < p[0] < 55.5 for _, v in hits for p in v)
    colors = _rows(path, "/world/robots/0/chassis", "Boxes3D:colors")
    manager = int("".join(f"{round(255 * c):02x}" for c in STATE_RGBA["manager"]), 16)
    assert colors[-1][1] == [manager]


def test_same_seed_gives_equal_recordings_and_another_seed_does_not(tmp_path):
    random_start = ["swarm.start=random"]  # start positions come from the seed
    a, _ = _record(tmp_path, "a.rrd", [*random_start, "run.seed=3"], duration=1.0)
    b, _ = _record(tmp_path, "b.rrd", [*random_start, "run.seed=3"], duration=1.0)
    c, sim_c = _record(tmp_path, "c.rrd", [*random_start, "run.seed=4"], duration=1.0)
    compare = [RERUN, "rrd", "compare"]
    assert subprocess.run([*compare, str(a), str(b)], capture_output=True).returncode == 0
    assert subprocess.run([*compare, str(a), str(c)], capture_output=True).returncode != 0
    assert recording_id(sim_c.scenario.name, 3) != recording_id(sim_c.scenario.name, 4)


def test_spawn_without_a_viewer_only_writes_the_file(tmp_path, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    sim = _sim()
    rec = RerunRecorder(tmp_path / "s.rrd", spawn=True)
    sim.recorders.append(rec)
    sim.run(0.5)
    assert any("no Rerun viewer" in n for n in rec.notes)
    assert (
        subprocess.run(
            [RERUN, "rrd", "verify", str(tmp_path / "s.rrd")], capture_output=True
        ).returncode
        == 0
    )


def test_auction_log_labels_each_packet_kind():
    trp = describe_message(make_message(_trp(2), 2, 5))
    assert trp[1] == "INFO" and trp[0].startswith("TRP sent: robot 2 → all [TaskRequestPacket]")
    failed = TaskReportPacket(1, 4, 2, 7, 9.0, ReportStatus.ERROR, True)
    text, level = describe_message(make_message(failed, 4, 6, to=2))
    assert text.startswith("failure: robot 4 → robot 2") and level == "ERROR"
    ok = TaskReportPacket(1, 4, 2, 7, 9.0, ReportStatus.EXECUTING, True)
    text, level = describe_message(make_message(ok, 4, 7, to=2))
    assert text.startswith("report: robot 4 → robot 2") and level == "DEBUG"
    timeout = ReleaseCommandPacket(3, 2, 4, 6, 40.0, ReleaseReason.TIMEOUT)
    text, level = describe_message(make_message(timeout, 2, 8, to=4))
    assert text.startswith("release (timeout)") and level == "WARN"
    error = ReleaseCommandPacket(3, 2, 4, 6, 40.0, ReleaseReason.ERROR)
    assert describe_message(make_message(error, 2, 9, to=4))[0].startswith("failure (error)")
    msg = make_message(_trp(2), 2, 5)
    corrupted = type(msg)(
        msg.mode, msg.message_id, msg.robot_id, msg.words, msg.checksum ^ 1, msg.sender
    )
    assert describe_message(corrupted) is None
