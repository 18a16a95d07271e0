"""An unstable run is reported truthfully: the time and robot of the first bad state, before
MuJoCo's automatic reset, and the last good poses (not the post-reset spawn poses)."""

from __future__ import annotations

import re

import mujoco
import numpy as np
import pytest

from mjswarm.dynamics import MujocoBackend, Unstable
from mjswarm.scenario import default_scenario
from mjswarm.sim import Simulation

SMALL = ["world.size=20", "tasks.specs=[]", "swarm.count=3", "world.obstacles.walls=false"]
RESETTING = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQPOS,
)


def _first_bad_step(world, model, robot: int, force: float):
    """Reference: step a fresh backend one mj_step at a time under the same push; the time
    before the first step that raised a resetting warning, and ``qpos`` then."""
    ref = MujocoBackend(world, model)
    d = ref.data
    d.xfrc_applied[ref.body[robot], 0] = force
    for _ in range(10_000):
        t, qpos = d.time, d.qpos.copy()
        before = [d.warning[w].number for w in RESETTING]
        mujoco.mj_step(model, d)
        if [d.warning[w].number for w in RESETTING] != before:
            return t, qpos
    raise AssertionError("the push never made the reference unstable")


@pytest.mark.parametrize(("robot", "force"), [(1, 1e8), (2, 3e7)])
def test_unstable_reports_first_bad_time_robot_and_last_good_pose(robot, force):
    sim = Simulation(default_scenario(SMALL))
    spawn = sim.backend.state().position.copy()
    t_bad, qpos_bad = _first_bad_step(sim.world, sim.model, robot, force)
    b = sim.backend
    b.data.xfrc_applied[b.body[robot], 0] = force
    b.set_wheels(np.zeros((sim.n, 2)))
    with pytest.raises(Unstable) as info:
        for _ in range(10_000):
            b.advance(sim.substeps)
    err = info.value
    assert err.time == pytest.approx(t_bad, abs=1e-9)
    assert err.robot == robot
    assert f"t={t_bad:.3f} s" in err.reason and f"robot {robot}" in err.reason
    assert np.allclose(b.data.qpos, qpos_bad, atol=1e-9)  # the last good state, kept
    state = b.state()  # its poses, not MuJoCo's reset to the spawn poses
    assert np.isfinite(state.position).all()
    assert not np.allclose(state.position[robot], spawn[robot], atol=1e-3)
    assert b.data.time == pytest.approx(t_bad, abs=1e-9)


def test_unstable_run_summary_keeps_last_good_pose():
    sim = Simulation(default_scenario([*SMALL, "run.duration=5"]))
    spawn = sim.backend.state().position.copy()
    b = sim.backend
    b.data.xfrc_applied[b.body[1], 0] = 1e7  # a push no motor can hold: robot 1 flies off
    result = sim.run()
    assert result.status == "unstable" and "robot 1" in result.reason
    t_bad = float(re.search(r"t=([0-9.]+) s", result.reason).group(1))
    assert result.sim_time <= t_bad < result.sim_time + 1.0 / sim.scenario.run.control_hz
    pose = result.summary["robots"][1]["final_pose"]
    assert np.isfinite(pose).all()
    # pushed off (it may bounce off the chassis-ground contact or a wall), not the spawn pose
    assert np.hypot(pose[0] - spawn[1][0], pose[1] - spawn[1][1]) > 1.0
    assert result.summary["sim_time_s"] == pytest.approx(result.sim_time)
