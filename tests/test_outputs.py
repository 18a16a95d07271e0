"""Nothing lost: outputs written atomically (a failed write leaves the destination as it was,
no symlink is followed), recorded arrays kept in blocks (spilled to disk) read back exactly."""

from __future__ import annotations

import errno
import json
import os
import resource
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjswarm import chunks
from mjswarm.chunks import ChunkedArray, RaggedLog
from mjswarm.outputs import write_json_atomic, write_npz
from mjswarm.record.run_log import RunLog
from mjswarm.scenario import load_scenario
from mjswarm.sim import Simulation

REPO = Path(__file__).resolve().parent.parent


def _run(*args: str, cwd: Path | None = None, preexec_fn=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "mjswarm.cli", "run", *args],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=cwd,
        env={**os.environ, "PYTHONPATH": str(REPO)},
        preexec_fn=preexec_fn,
    )


KINEMATIC = ("--set", 'run.dynamics="kinematic"', "--quiet")


def _loads(out: Path) -> dict[str, object]:
    """Every output file of a run folder, loaded (raises on a truncated or corrupt one)."""
    loaded: dict[str, object] = {}
    for path in sorted(out.iterdir()):
        if path.name.startswith("."):
            continue
        if path.suffix == ".json":
            loaded[path.name] = json.loads(path.read_text())
        elif path.suffix == ".npz":
            with np.load(path) as z:
                loaded[path.name] = {k: z[k] for k in z.files}
    return loaded


@pytest.fixture
def small_blocks(monkeypatch):
    monkeypatch.setattr(chunks, "BLOCK_BYTES", 64)


def test_chunked_rows_spilled_to_disk_read_back_exactly(tmp_path, small_blocks):
    rng = np.random.default_rng(3)
    ref = rng.normal(size=(257, 5, 4))
    arr = ChunkedArray((5, 4), float)
    arr.spill_to(tmp_path)
    for row in ref[:100]:
        arr.append(row)
    arr.extend(ref[100:])
    assert arr.shape == ref.shape and arr._spilled > 0
    np.testing.assert_array_equal(arr.array(), ref)
    np.testing.assert_array_equal(arr.read(13, 200), ref[13:200])
    np.testing.assert_array_equal(np.concatenate(list(arr.blocks(7))), ref)
    assert list(tmp_path.iterdir()) == []  # the spill file has no name


def test_a_failing_spill_keeps_the_rows_in_memory(tmp_path, small_blocks, monkeypatch):
    ref = np.arange(300.0).reshape(-1, 3)
    arr = ChunkedArray((3,), float)
    arr.spill_to(tmp_path)
    arr.extend(ref[:50])

    def full(data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(arr._file, "write", full)
    arr.extend(ref[50:])
    assert arr.spill_error is not None and arr.spill_error.errno == errno.ENOSPC
    np.testing.assert_array_equal(arr.array(), ref)


def test_a_spilled_record_holds_one_block_in_memory_whatever_its_length(tmp_path, small_blocks):
    spilled, kept = ChunkedArray((3,), float), ChunkedArray((3,), float)
    spilled.spill_to(tmp_path)
    rows = np.arange(3000.0).reshape(-1, 3)
    spilled.extend(rows[:5])
    early = spilled.memory_bytes
    spilled.extend(rows[5:])
    kept.extend(rows)
    assert spilled.memory_bytes == early <= chunks.BLOCK_BYTES
    assert kept.memory_bytes >= rows.nbytes  # without a spill file every block stays
    log = RaggedLog(2)
    log.spill_to(tmp_path)
    for k in range(500):
        log.append([{"a": float(k), "b": 1.0}, {"c": 2.0}])
    assert log.memory_bytes <= 3 * chunks.BLOCK_BYTES  # one block per name


def test_a_recorded_run_keeps_a_few_megabytes_of_samples_in_memory(tmp_path):
    """What ``mjswarm run`` records (trajectory, run log), spilled, holds one block per record:
    the same for a 10 s run as for a simulated day, and a tenth of the soak's +50 MB budget."""
    log = RunLog(tmp_path)
    sim = Simulation(load_scenario(None, ['run.dynamics="kinematic"']), recorders=[log])
    sim.spill_to(tmp_path)
    sim.run(duration=10.0)
    own = sum(r.memory_bytes for r in (sim.trajectory_t, sim.trajectory, sim.orientation))
    assert len(log._fitness.names) > 0 and len(log._activity.names) > 0
    assert own + log.memory_bytes <= 5e6


def test_ragged_log_is_names_in_first_seen_order_with_nan_where_absent(tmp_path, small_blocks):
    log = RaggedLog(2)
    log.spill_to(tmp_path)
    samples = [[{"a": 1.0}, {}], [{"a": 2.0, "b": 3.0}, {"c": 4.0}]] * 40
    for s in samples:
        log.append(s)
    arr = log.array()
    assert list(log.names) == ["a", "b", "c"] and arr.shape == (80, 2, 3)
    np.testing.assert_array_equal(arr[0], [[1.0, np.nan, np.nan], [np.nan] * 3])
    np.testing.assert_array_equal(arr[1], [[2.0, 3.0, np.nan], [np.nan, np.nan, 4.0]])
    np.testing.assert_array_equal(np.concatenate(list(log.blocks())), arr)


def test_streamed_npz_loads_as_numpy_wrote_it(tmp_path, small_blocks):
    rows = np.random.default_rng(0).integers(-5, 5, size=(99, 3)).astype(np.int8)
    arr = ChunkedArray((3,), np.int8)
    arr.extend(rows)
    plain = {"scalar": np.array(0.5), "grid": np.eye(3)}
    write_npz(tmp_path / "a.npz", {"rows": arr, **plain})
    with np.load(tmp_path / "a.npz") as z:
        assert z.files == ["rows", "scalar", "grid"]
        assert z["rows"].dtype == np.int8
        np.testing.assert_array_equal(z["rows"], rows)
        np.testing.assert_array_equal(z["grid"], plain["grid"])
        assert float(z["scalar"]) == 0.5


class _FailingBlocks:
    """A BlockArray whose second block fails as a full disk does."""

    dtype = np.dtype(float)
    shape = (200, 10)

    def blocks(self):
        yield np.zeros((100, 10))
        raise OSError(errno.ENOSPC, "No space left on device")


def test_a_write_failing_midway_names_the_file_and_leaves_the_old_one(tmp_path):
    target = tmp_path / "trajectory.npz"
    write_npz(target, {"time": np.arange(3.0)})
    before = target.read_bytes()
    with pytest.raises(OSError) as err:
        write_npz(target, {"time": _FailingBlocks()})
    assert err.value.errno == errno.ENOSPC and err.value.filename == str(target)
    assert target.read_bytes() == before
    assert [p.name for p in tmp_path.iterdir()] == ["trajectory.npz"]  # no temp file left


def test_json_write_does_not_follow_a_planted_symlink(tmp_path):
    victim = tmp_path / "victim.txt"
    victim.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / "summary.json").symlink_to(victim)
    write_json_atomic(out / "summary.json", {"status": "ok"})
    assert victim.read_text() == "keep"
    assert not (out / "summary.json").is_symlink()
    assert json.loads((out / "summary.json").read_text()) == {"status": "ok"}


def test_run_replaces_planted_symlinks_and_never_writes_through_them(tmp_path):
    out = tmp_path / "run"
    out.mkdir()
    victims = {}
    # at the outputs, and at the fixed temporary name the run log once used
    for name in ("trajectory.npz", "timeseries.npz", "summary.json", ".timeseries.tmp.npz"):
        victim = tmp_path / f"victim-{name.strip('.')}"
        victim.write_text("keep")
        (out / name).symlink_to(victim)
        victims[name] = victim
    proc = _run("--set", "run.duration=1", *KINEMATIC, "--out", str(out))
    assert proc.returncode == 0, proc.stderr
    assert all(v.read_text() == "keep" for v in victims.values())
    for name in ("trajectory.npz", "timeseries.npz", "summary.json"):
        assert not (out / name).is_symlink()
    assert _loads(out)["summary.json"]["status"] == "ok"


def _file_size_limit(limit: int):
    def set_limit() -> None:  # a write past ``limit`` bytes fails (EFBIG) as a full disk would
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    return set_limit


def test_a_failing_disk_names_the_file_exits_2_and_leaves_every_file_valid(tmp_path):
    out = tmp_path / "run"
    first = _run("--set", "run.duration=1", *KINEMATIC, "--out", str(out))
    assert first.returncode == 0, first.stderr
    old = _loads(out)
    proc = _run(
        "--set", "run.duration=2", *KINEMATIC, "--out", str(out), preexec_fn=_file_size_limit(4096)
    )
    assert proc.returncode == 2, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "Traceback" not in proc.stderr
    assert f"{out}{os.sep}" in errors[0] and "File too large" in errors[0]
    now = _loads(out)  # nothing truncated: every file there loads
    assert "summary.json" not in now  # the save did not finish, and the folder says so
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    failed = Path(errors[0].split(": ")[1]).name
    assert failed in old and failed in now  # the file that failed is still the old one
    np.testing.assert_equal(now[failed], old[failed])


def test_empty_out_is_an_error_and_writes_nothing(tmp_path):
    proc = _run("--set", "run.duration=1", *KINEMATIC, "--out", "", cwd=tmp_path)
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1].startswith("error: argument --out")
    assert list(tmp_path.iterdir()) == []
