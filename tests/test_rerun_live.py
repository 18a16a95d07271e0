"""Rerun per robot (forces in the robot's frame, own maps, sent/received packets), the
``--rerun-every`` stride, and streaming to a viewer that never hangs the run."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import socket
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from test_rerun import RERUN, _rows, _sim

from mjswarm.messages import TaskRequestPacket
from mjswarm.record import rerun_viewer
from mjswarm.record.rerun import RerunRecorder
from mjswarm.record.rerun_viewer import (
    ViewerAddress,
    parse_address,
    parse_stride,
    reach_viewer,
    spawn_command,
)


def _free_port() -> int:
    """A TCP port nothing listens on (bound, then released)."""
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _record(tmp_path: Path, name: str, duration: float = 2.0, controller: bool = True, **kw):
    """A recording of two robots (scripted controllers unless ``controller`` is False)."""
    path = tmp_path / name
    sim = _sim(controller=controller)
    sim.recorders.append(RerunRecorder(path, **kw))
    assert sim.run(duration).status == "ok"
    return path, sim


def _verifies(path: Path) -> bool:
    return subprocess.run([RERUN, "rrd", "verify", str(path)], capture_output=True).returncode == 0


def test_each_robot_has_its_forces_in_its_own_frame(tmp_path):
    path, sim = _record(tmp_path, "f.rrd", force_scale=2.0)
    rot = sim.data.xmat[sim.backend.body[1]].reshape(3, 3)
    for name, world in (("final", (1.0, 0.0, 0.0)), ("obstacle_avoidance", (-0.5, 0.2, 0.0))):
        rows = _rows(path, f"/world/robots/1/forces/{name}", "Arrows3D:vectors")
        assert [t for t, _ in rows] == list(range(1, 21))  # one arrow per tick
        local = np.asarray(rows[-1][1][0])
        np.testing.assert_allclose(rot @ local, 2.0 * np.asarray(world), atol=1e-5)
        origin = _rows(path, f"/world/robots/1/forces/{name}", "Arrows3D:origins")[-1][1][0]
        np.testing.assert_allclose(origin, (0.0, 0.0, 0.3))  # above the robot, riding with it


def test_auction_packets_are_logged_per_robot_sent_and_received(tmp_path):
    path, _ = _record(tmp_path, "a.rrd")
    sent = _rows(path, "/robots/0/auction/sent", "TextLog:text")
    assert [t for t, _ in sent] == [3]
    text = sent[0][1][0]
    assert text.startswith("sent TRP → all [TaskRequestPacket]")
    for field in (f.name for f in dataclasses.fields(TaskRequestPacket)):  # Table 3, every one
        assert f" {field}=" in text
    received = _rows(path, "/robots/1/auction/received", "TextLog:text")
    assert [t for t, _ in received] == [3]  # perfect comms: delivered the same tick
    assert received[0][1][0].startswith("received TRP from robot 0 [TaskRequestPacket]")
    assert _rows(path, "/robots/0/auction/received", "TextLog:text") == []  # not to itself
    assert _rows(path, "/robots/1/auction/sent", "TextLog:text") == []


def test_each_robot_logs_its_own_maps(tmp_path):
    path, sim = _record(tmp_path, "m.rrd", controller=False, duration=3.0, coverage_every=1.0)
    for name in ("coverage", "obstacle", "target", "fitness_coverage"):
        rows = _rows(path, f"/robots/0/maps/{name}", "Tensor:data")
        assert len(rows) >= 4  # start, every second, end
    last = _rows(path, "/robots/1/maps/coverage", "Tensor:data")[-1][1][0]
    counts = sim.controllers[1].maps.coverage.counts
    assert last["shape"] == [counts.shape[1], counts.shape[0]]
    assert sum(last["buffer"]) == counts.sum() > 0  # the robot's own visits


def test_stride_thins_poses_and_series_but_keeps_every_event(tmp_path):
    path, _ = _record(tmp_path, "s.rrd", every=5)
    poses = _rows(path, "/world/robots/0", "Transform3D:translation")
    assert [t for t, _ in poses] == [0, 5, 10, 15, 20]
    assert [t for t, _ in _rows(path, "/robots/0/fitness/trf", "Scalars:scalars")] == [
        5,
        10,
        15,
        20,
    ]
    assert [t for t, _ in _rows(path, "/events/auction", "TextLog:text")] == [3]  # not thinned
    full, _ = _record(tmp_path, "full.rrd")
    assert path.stat().st_size < full.stat().st_size


def test_connect_to_a_closed_port_warns_and_the_run_completes(tmp_path):
    port = _free_port()
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "mjswarm", "run", "--quiet", "--out", str(out)]
        + ["--set", "run.duration=1", "--set", "swarm.count=2"]
        + ["--rerun", str(tmp_path / "c.rrd"), "--rerun-connect", f"127.0.0.1:{port}"],
        capture_output=True,
        text=True,
        timeout=120,  # a hang fails here
    )
    assert proc.returncode == 0, proc.stderr
    assert f"no Rerun viewer answered at 127.0.0.1:{port}" in proc.stderr
    assert "recording to" in proc.stderr
    assert json.loads((out / "summary.json").read_text())["status"] == "ok"
    assert _verifies(tmp_path / "c.rrd")


def test_connect_streams_to_a_running_viewer_server(tmp_path):
    port = _free_port()
    # its own process group: the `rerun` entry point is a Python wrapper that starts the
    # viewer binary as its child, and stopping only the wrapper would leave the server running
    server = subprocess.Popen(
        [RERUN, "--serve-grpc", "--bind", "127.0.0.1", "--port", str(port)],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        addr = ViewerAddress("127.0.0.1", port)
        assert rerun_viewer.wait_for_viewer(addr, 30.0, alive=server), "rerun did not listen"
        path, _ = _record(tmp_path, "live.rrd", connect=addr)
        assert _verifies(path)
    finally:
        os.killpg(server.pid, signal.SIGTERM)
        server.wait(30)


def test_a_spawned_viewer_listens_on_loopback_only():
    cmd = spawn_command("rerun", 9876)
    assert cmd[cmd.index("--bind") + 1] == "127.0.0.1"
    assert cmd[cmd.index("--port") + 1] == "9876"


def test_a_spawned_viewer_that_exits_is_a_warning_not_a_wait(tmp_path, monkeypatch):
    fake = tmp_path / "rerun"
    fake.write_text("#!/bin/sh\nexit 3\n")
    fake.chmod(0o755)
    monkeypatch.setattr(rerun_viewer, "rerun_executable", lambda: str(fake))
    addr, warning = reach_viewer(spawn=True, connect=None, port=_free_port())
    assert addr is None
    assert "exited (status 3) before listening" in warning


@pytest.mark.parametrize(
    ("text", "host", "port"),
    [
        ("127.0.0.1", "127.0.0.1", 9876),
        ("localhost:9000", "localhost", 9000),
        (":9001", "127.0.0.1", 9001),
        ("9002", "127.0.0.1", 9002),
        ("rerun+http://10.0.0.2:9003/proxy", "10.0.0.2", 9003),
        ("[::1]:9004", "::1", 9004),
    ],
)
def test_viewer_addresses_parse(text, host, port):
    addr = parse_address(text)
    assert (addr.host, addr.port) == (host, port)


@pytest.mark.parametrize("text", ["host:0", "host:70000", "host:x", "a b"])
def test_bad_viewer_addresses_are_refused(text):
    with pytest.raises(ValueError, match="HOST"):
        parse_address(text)


def test_bad_stride_is_one_error_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "mjswarm", "run", "--rerun-every", "0", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert proc.returncode == 2
    assert parse_stride("3") == 3
    assert [ln for ln in proc.stderr.splitlines() if ln.startswith("error:")] == [
        "error: argument --rerun-every: expected a whole number of control ticks in "
        "[1, 1000000], got '0'"
    ]
