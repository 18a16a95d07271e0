"""Fault injection (thesis §6.5.3, Table 17) and fault-tolerant allocation, through the same
interfaces as normal operation: motors (physics), obstacle sensor, noise, comm unit, target
lock; exclusion and re-entry from the fitness sum alone (§4.2.2.7)."""

from __future__ import annotations

import glob
import math
from pathlib import Path

import numpy as np
import pytest
from helpers import ConstantWheels, one_robot, speeds

from controllers.planner.fitness_functions import TABLE6
from mjswarm.allocation_metrics import linearity
from mjswarm.faults import split_by_windows
from mjswarm.messages import TaskAcknowledgePacket, TaskInformPacket, make_message
from mjswarm.robot import TRACK_WIDTH, WHEEL_RADIUS
from mjswarm.scenario import default_scenario, load_scenario
from mjswarm.sim import Simulation
from mjswarm.types import ControlOutput, WheelCommand

SCENARIOS = Path(__file__).resolve().parents[1] / "scenarios"
WHEEL = 8.0  # rad/s commanded on both wheels
V0 = WHEEL * WHEEL_RADIUS  # m/s nominal speed over ground


def fault(kind: str, start: float, stop: float, robot: int = 0, **kw) -> str:
    """One ``[[faults]]`` entry as TOML inline-table text."""
    extra = "".join(f", {k}={v!r}".replace("'", '"') for k, v in kw.items())
    return f'{{robot={robot}, kind="{kind}", start={start}, stop={stop}{extra}}}'


def faults(*entries: str) -> str:
    return f"faults=[{', '.join(entries)}]"


def window_mean(sim: Simulation, values: np.ndarray, t0: float, t1: float) -> float:
    t = np.asarray(sim.trajectory_t)[1:]
    return float(values[(t > t0) & (t <= t1)].mean())


class Trace:
    """Recorder: per tick (after it), sim time, every planner's fitness sum and F_oaf, chassis
    contacts, communication failures and allocation counters, the acknowledges (TAPs) waiting
    in each inbox for the next tick, and robot 0's obstacle-sensor reach and blind bearing."""

    def __init__(self) -> None:
        self.t, self.net, self.oaf, self.contact, self.taps = [], [], [], [], []
        self.reach, self.bearing = [], []  # robot 0's farthest obstacle point (m), nearest bearing
        self.cf, self.responses, self.allocated, self.managed = [], [], [], []

    def on_start(self, sim):
        pass

    def on_tick(self, sim, tick):
        self.t.append(tick.time)
        self.net.append([p.fitness.net for p in sim.team.planners])
        self.oaf.append([p.fitness.terms["oaf"] for p in sim.team.planners])
        self.contact.append(tick.state.chassis_contact.copy())
        self.cf.append([p.fitness.communication_failures for p in sim.team.planners])
        self.responses.append([p.stats["responses"] for p in sim.team.planners])
        self.allocated.append([p.stats["allocated"] for p in sim.team.planners])
        self.managed.append([p.stats["managed"] for p in sim.team.planners])
        p = tick.perceptions[0]
        rel = p.obstacle_points[:, :2] - p.position[:2]
        bearing = np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - p.yaw)))
        self.reach.append(np.hypot(rel[:, 0], rel[:, 1]).max(initial=0.0))
        self.bearing.append(np.abs(bearing).min(initial=np.pi))
        self.taps.append(
            [
                sum(
                    isinstance(m.packet(), TaskAcknowledgePacket) and m.packet().worker_id == i
                    for m in box
                )
                for i, box in enumerate(sim.inboxes)
            ]
        )

    def on_end(self, sim, result):
        self.t, self.net, self.oaf = map(np.asarray, (self.t, self.net, self.oaf))
        self.contact, self.taps = np.asarray(self.contact), np.asarray(self.taps)
        self.reach, self.bearing = np.asarray(self.reach), np.asarray(self.bearing)
        for name in ("cf", "responses", "allocated", "managed"):
            setattr(self, name, np.asarray(getattr(self, name)))


# -- motor degradation: physics, not a speed clamp ----------------------------------------------


def test_motor_degradation_slows_the_robot_to_the_gain_fraction_and_restoring_restores_it():
    sim = one_robot(
        [faults(fault("motor_degradation", 4.0, 10.0, magnitude=0.1)), "run.duration=16"],
        ConstantWheels(WHEEL, WHEEL),
    )
    for _ in range(80):  # to t = 8 s, inside the fault
        sim.step()
    ctrl, wheel_speed = (
        sim.data.ctrl[sim.backend.act[0]].copy(),
        sim.backend.state().wheel_speeds[0],
    )
    for _ in range(80):
        sim.step()
    v, _ = speeds(sim)
    assert window_mean(sim, v, 2.0, 4.0) == pytest.approx(V0, rel=0.03)
    assert window_mean(sim, v, 6.0, 10.0) == pytest.approx(0.1 * V0, rel=0.15)
    assert window_mean(sim, v, 12.0, 16.0) == pytest.approx(V0, rel=0.03)
    # the command is unchanged: the weaker motor, not a clamp, holds the wheels at ~10 %
    np.testing.assert_allclose(ctrl, WHEEL)
    np.testing.assert_allclose(wheel_speed, 0.1 * WHEEL, rtol=0.15)
    # and the robot coasts down with its inertia instead of jumping to the new speed
    assert window_mean(sim, v, 4.0, 4.3) > 0.5 * V0
    (entry,) = sim.faults.windows()
    assert (entry["applied_at"], entry["restored_at"]) == pytest.approx((4.0, 10.0))


def test_one_wheel_motor_fault_makes_the_robot_veer_under_equal_wheel_commands():
    sim = one_robot(
        [
            faults(fault("motor_degradation", 3.0, 9.0, magnitude=0.3, wheel="left")),
            "run.duration=14",
        ],
        ConstantWheels(WHEEL, WHEEL),
    )
    sim.run()
    _, yaw_rate = speeds(sim)
    drift = WHEEL_RADIUS * WHEEL * (1.0 - 0.3) / TRACK_WIDTH  # rad/s, left wheel slower: turns left
    assert abs(window_mean(sim, yaw_rate, 1.0, 3.0)) < 0.02
    assert window_mean(sim, yaw_rate, 5.0, 9.0) == pytest.approx(drift, rel=0.1)
    assert abs(window_mean(sim, yaw_rate, 11.0, 14.0)) < 0.02


def test_kinematic_backend_takes_motor_degradation_as_its_wheel_speed_scale():
    sim = one_robot(
        [
            'run.dynamics="kinematic"',
            faults(
                fault("motor_degradation", 1.0, 3.0, magnitude=0.1),
                fault("motor_degradation", 4.0, 6.0, magnitude=0.3, wheel="right"),
            ),
            "run.duration=7",
        ],
        ConstantWheels(WHEEL, WHEEL),
    )
    sim.run()
    v, yaw_rate = speeds(sim)
    assert window_mean(sim, v, 0.0, 1.0) == pytest.approx(V0)
    assert window_mean(sim, v, 1.0, 3.0) == pytest.approx(0.1 * V0)
    assert window_mean(sim, yaw_rate, 4.0, 6.0) == pytest.approx(
        -WHEEL_RADIUS * WHEEL * 0.7 / TRACK_WIDTH
    )
    np.testing.assert_allclose(sim.backend.speed_scale, 1.0)


def test_overlapping_faults_of_one_robot_compose_and_all_restore_to_nominal():
    sim = one_robot(
        [
            faults(
                fault("motor_degradation", 0.5, 2.0, magnitude=0.5, wheel="left"),
                fault("motor_degradation", 1.0, 1.5, magnitude=0.4),
                fault("obstacle_avoidance", 0.5, 2.0, magnitude=0.5, sector=[-30.0, 60.0]),
                fault("obstacle_avoidance", 1.0, 1.5, magnitude=0.6, sector=[-60.0, 120.0]),
                fault("sensor_noise", 1.0, 1.5, magnitude=3.0),
            )
        ],
        ConstantWheels(0.0, 0.0),
    )
    m, act, health = sim.model, sim.backend.act[0], sim.sensors.health
    nominal = m.actuator_gainprm[act, 0].copy()
    seen = {}
    for _ in range(25):
        sim.step()
        seen[round(sim.time, 1)] = (
            m.actuator_gainprm[act, 0] / nominal,
            float(health.obstacle_range_scale[0]),
            np.degrees(health.dead_sector[0]),
            float(health.noise_scale[0]),
            bool(sim.faulty[0]),
        )
    # after the tick that applied them (faults switch at the start of a tick)
    gain, scale, sector, noise, faulty = seen[0.7]
    np.testing.assert_allclose(gain, [0.5, 1.0])
    assert (scale, noise, faulty) == (pytest.approx(0.5), 1.0, True)
    np.testing.assert_allclose(sector, [-30.0, 60.0])
    gain, scale, sector, noise, _ = seen[1.2]
    np.testing.assert_allclose(gain, [0.2, 0.4])
    assert (scale, noise) == (pytest.approx(0.3), pytest.approx(3.0))
    np.testing.assert_allclose(sector, [-60.0, 120.0])  # the widest dead sector
    gain, scale, sector, noise, faulty = seen[1.7]
    np.testing.assert_allclose(gain, [0.5, 1.0])
    gain, scale, sector, noise, faulty = seen[2.5]
    np.testing.assert_allclose(gain, [1.0, 1.0])
    np.testing.assert_allclose(m.actuator_forcerange[act], sim.backend._nominal_forcerange[0])
    assert (scale, noise, faulty) == (1.0, 1.0, False)
    np.testing.assert_allclose(sector, [0.0, 0.0])


# -- sensors and communication unit ----------------------------------------------------------


def test_sensor_noise_fault_multiplies_the_obstacle_range_noise():
    wall = 'world.obstacles.items=[{shape="box", position=[53.0, 50.0], size=[0.5, 6.0]}]'
    sim = one_robot(
        [
            wall,
            "world.obstacles.clearance=0.0",
            faults(fault("sensor_noise", 15.0, 30.0, magnitude=3.0)),
        ],
        ConstantWheels(0.0, 0.0),
    )
    ahead = []
    for _ in range(300):
        p = sim.detect(sim.backend.state())[0]
        rel = p.obstacle_points[:, :2] - p.position[:2]
        bearing = np.angle(np.exp(1j * (np.arctan2(rel[:, 1], rel[:, 0]) - p.yaw)))
        front = np.abs(bearing) < 0.05  # the ray straight ahead
        assert front.sum() == 1
        ahead.append(float(np.hypot(*rel[front][0])))
        sim.step()
    ahead = np.asarray(ahead)
    healthy, noisy = ahead[10:150].std(), ahead[151:].std()
    assert healthy == pytest.approx(0.05 * ahead[10:150].mean(), rel=0.25)  # §5.5: 5 % of range
    assert noisy / healthy == pytest.approx(3.0, rel=0.2)


class Chatter:
    """Broadcasts one inform packet every tick and remembers whom it heard."""

    def __init__(self, robot: int) -> None:
        self.robot, self.count, self.heard = robot, 0, []

    def step(self, perception, inbox=()):
        self.heard.append((perception.time, {m.sender for m in inbox}))
        self.count += 1
        packet = TaskInformPacket(self.count, self.robot, 0, 0, perception.time, True)
        return ControlOutput(
            WheelCommand(0.0, 0.0), outbox=(make_message(packet, self.robot, self.count),)
        )


def test_comm_unit_fault_stops_sending_and_receiving_until_restored():
    brains = [Chatter(0), Chatter(1), Chatter(2)]
    sc = default_scenario(
        ["swarm.count=3", "run.duration=3", faults(fault("comm_unit", 1.0, 2.0, robot=1))]
    )
    Simulation(sc, controller_factory=lambda i, s, d, r: brains[i]).run()

    def heard(robot: int, t0: float, t1: float) -> set[int]:
        return set().union(*(s for t, s in brains[robot].heard if t0 < t <= t1))

    # a message sent at one tick is heard at the next; faults switch after that tick's delivery,
    # so the unit is off for what is heard from 1.2 s to 2.1 s
    assert heard(0, 0.0, 1.0) == {1, 2} and heard(1, 0.0, 1.0) == {0, 2}
    assert heard(0, 1.15, 2.0) == {2} and heard(1, 1.15, 2.0) == set()
    assert heard(0, 2.15, 3.0) == {1, 2} and heard(1, 2.15, 3.0) == {0, 2}


# -- obstacle-avoidance fault: a blind sector makes real collisions that feed F_oaf -------------


def _wanderer(fault_text: str | None, duration: float) -> tuple[Simulation, Trace]:
    """One robot wandering (no tasks) in a walled 30 x 30 m region with Table 6 fitness."""
    over = [
        "swarm.count=1",
        "world.size=30",
        "tasks.specs=[]",
        'controller.name="behavior"',
        'allocation.fitness="table6"',
        f"run.duration={duration}",
    ]
    trace = Trace()
    sim = Simulation(
        default_scenario(over + ([fault_text] if fault_text else [])), recorders=[trace]
    )
    sim.run()
    return sim, trace


@pytest.fixture(scope="module")
def blind_wanderer():
    """The wanderer with its obstacle sensor at 30 % range and blind over its front half from
    40 s to 120 s, run to 450 s."""
    blind = fault("obstacle_avoidance", 40.0, 120.0, magnitude=0.3, sector=[-90.0, 180.0])
    return _wanderer(faults(blind), 450.0)


def contact_onsets(trace: Trace, robot: int = 0) -> np.ndarray:
    """Times (s) of the ticks in which a chassis contact began."""
    contact = trace.contact[:, robot]
    return trace.t[1:][contact[1:] & ~contact[:-1]]


def test_dead_obstacle_sensor_sector_causes_chassis_contacts_that_raise_oaf(blind_wanderer):
    healthy, _ = _wanderer(None, 150.0)
    sim, trace = blind_wanderer
    assert healthy.backend.collisions[0] == 0  # same seed, working sensor: it avoids the walls
    onsets = contact_onsets(trace)
    assert len(onsets) >= 1
    assert onsets.min() > 40.0 and onsets.max() < 125.0
    assert sim.team.planners[0].fitness.avoidance_failures == len(onsets)
    # F_oaf jumps to F1 = 50 at each contact onset and pushes the fitness sum below zero
    at = np.searchsorted(trace.t, onsets[0])
    assert trace.oaf[at + 1, 0] == pytest.approx(TABLE6.avoidance_failure.F1, rel=0.01)
    assert trace.net[at - 1, 0] >= 0.0 > trace.net[at + 1, 0]
    # the faulty sensor really is short (30 % of ODSR = 5 m) and blind over its front half
    during = (trace.t > 40.1) & (trace.t <= 120.0)
    assert trace.reach[during].max() < 0.3 * 5.0 * 1.25
    assert trace.bearing[during].min() > math.radians(89.0)
    assert trace.reach[~during].max() > 3.0 and trace.bearing[~during].min() < math.radians(30.0)


def test_excluded_robot_reenters_once_its_failure_fitness_decays_below_its_success(blind_wanderer):
    sim, trace = blind_wanderer
    onsets = contact_onsets(trace)
    intervals = sim.watch.intervals(0, sim.time)
    assert intervals and intervals[0][0] == pytest.approx(onsets[0] + sim.dt)
    first, end = intervals[-1]
    assert end < sim.time  # back to F_success − F_failure ≥ 0 before the run ended
    assert sim.team.planners[0].can_allocate
    # the "confidence interval" (§6.5.3.2) outlasts the fault: F_oaf = 50·2^(−Δt/100) must fall
    # under F_success ≤ 30 (Table 6 bounds), at least 100·log2(50/30) = 74 s after the last failure
    last = onsets[onsets < end].max()
    assert end > 120.0
    assert end - last >= TABLE6.avoidance_failure.t_half * math.log2(50.0 / 30.0)
    k = int(np.searchsorted(trace.t, end))
    assert trace.oaf[k, 0] == pytest.approx(trace.net[k, 0] + trace.oaf[k, 0], abs=0.5)


# -- end to end: small versions of the shipped fault scenarios ----------------------------------


def window(sim: Simulation) -> tuple[float, float]:
    """The (only) fault's window (s)."""
    (spec,) = sim.scenario.faults
    return spec.start, spec.stop


def no_bids_while_excluded(trace: Trace, robot: int = 0) -> None:
    """Below zero a robot neither answers requests nor has acknowledges to process (§6.5.3)."""
    below = trace.net[1:, robot] < 0.0
    bid = np.diff(trace.responses[:, robot]) > 0
    assert not (bid & below).any()
    got = trace.taps[:-1, robot] > 0  # processed at the next tick, with that tick's sum
    assert (trace.net[1:, robot][got] >= 0.0).all()


def small_target_lock_run(seed: int = 0):
    """scenarios/fault_target_lock.toml with its fault window moved to 20-500 s, 800 s long
    (a failure late in the window still leaves a long exclusion to watch)."""
    over = ["run.duration=800", f"run.seed={seed}", faults(fault("target_lock", 20.0, 500.0))]
    trace = Trace()
    sim = Simulation(load_scenario(SCENARIOS / "fault_target_lock.toml", over), recorders=[trace])
    result = sim.run()
    assert result.status == "ok"
    return sim, trace, result.summary


@pytest.fixture(scope="module")
def target_lock_run():
    """The first of a few seeds in which robot 0 is allocated a task inside the fault window
    (and so fails to lock it). Which robot wins which auction over 800 s of contact dynamics
    changes with the last bits of the arithmetic, which differ between machines
    (docs/thesis-notes.md, "Runs are bit-identical on one machine"), so the test does not hang
    on one seed."""
    for seed in (0, 2, 1, 3):
        run = small_target_lock_run(seed)
        if len(_lock_failures(*run[:2])) and run[2]["robots"][0]["allocation_times"]:
            return run  # it failed in the window, and won a task some time (for the split)
    pytest.fail("robot 0 was never allocated a task in the fault window of any seed tried")


def _lock_failures(sim: Simulation, trace: Trace) -> np.ndarray:
    """Tick indices of robot 0's communication failures inside the fault window."""
    start, stop = window(sim)
    new = np.flatnonzero(np.diff(trace.cf[:, 0]) > 0) + 1
    return new[(trace.t[new] >= start) & (trace.t[new] < stop)]


def _first_lock_failure(sim: Simulation, trace: Trace) -> int:
    """Tick index of robot 0's first communication failure inside the fault window."""
    new = _lock_failures(sim, trace)
    assert len(new) >= 1  # it was allocated a task and could not lock it
    return int(new[0])


def test_target_locked_robot_goes_below_zero_at_its_first_failure_and_gets_no_acknowledge(
    target_lock_run,
):
    sim, trace, summary = target_lock_run
    start, stop = window(sim)
    j = _first_lock_failure(sim, trace)
    # the failure happens while the acknowledge is processed, after this tick's fitness sum:
    # the next tick's sum has F_cff = 50 (Table 6) > F_success, near F_success − 50 (thesis −28.5)
    success = trace.net[j, 0]
    assert success >= 0.0 > trace.net[j + 1, 0]
    assert trace.net[j + 1, 0] == pytest.approx(success - TABLE6.communication_failure.F1, abs=0.5)
    robot = summary["robots"][0]
    assert any(a == pytest.approx(trace.t[j + 1]) for a, _ in robot["excluded_intervals"])
    inside = (trace.t >= start) & (trace.t < stop)
    assert np.ptp(trace.allocated[inside, 0]) == 0  # it never became a worker during the fault
    assert (trace.taps[:, 0] > 0).any()
    no_bids_while_excluded(trace)
    awards = robot["allocation_times"]
    assert not any(a <= t < b for a, b in robot["excluded_intervals"] for t in awards)
    split = robot["allocations_in_fault_window"]
    assert (split["inside"], split["outside"]) == split_by_windows(awards, [[start, stop]])
    assert split["inside"] + split["outside"] == len(awards) > 0


def test_healthy_team_keeps_allocating_linearly_while_one_robot_is_excluded(target_lock_run):
    sim, trace, summary = target_lock_run
    j = _first_lock_failure(sim, trace)
    ((first, end),) = [
        iv
        for iv in summary["robots"][0]["excluded_intervals"]
        if iv[0] == pytest.approx(trace.t[j + 1])
    ]
    assert end - first > 100.0
    healthy = np.sort(np.concatenate([r["allocation_times"] for r in summary["robots"][1:]]))
    times = np.arange(first, end, 10.0)
    cumulative = np.searchsorted(healthy, times)
    assert cumulative[-1] - cumulative[0] >= 4
    assert linearity(times, cumulative) > 0.85
    during = (cumulative[-1] - cumulative[0]) / (times[-1] - times[0])
    before = np.searchsorted(healthy, first) / first
    assert during > 0.5 * before  # the four healthy robots carry on at their pace


def small_obstacle_fault_run(seed: int = 2):
    """scenarios/fault_obstacle_avoidance.toml scaled down: 3 robots, a walled 30 x 30 m region
    (the walls are the obstacles), one two-robot sync task; robot 0's obstacle sensor keeps
    30 % of its range and is blind over its front half from 20 s to 150 s."""
    over = [
        "world.size=30",
        "world.obstacles.density=0.0",
        "swarm.count=3",
        f"run.seed={seed}",
        'tasks.specs=[{kind="sync", count=1, subtasks=[{kind="uncorrelated", count=2, execution_time=30.0}]}]',
        "run.duration=450",
        faults(fault("obstacle_avoidance", 20.0, 150.0, magnitude=0.3, sector=[-90.0, 180.0])),
    ]
    trace = Trace()
    sim = Simulation(
        load_scenario(SCENARIOS / "fault_obstacle_avoidance.toml", over), recorders=[trace]
    )
    result = sim.run()
    assert result.status == "ok"
    return sim, trace, result.summary


@pytest.fixture(scope="module")
def obstacle_fault_run():
    """The first of a few seeds in which the blinded robot 0 touches a wall inside the fault
    window (whether it drives into one is chance; what follows a touch is the test)."""
    for seed in (2, 0, 1, 3):
        sim, trace, summary = small_obstacle_fault_run(seed)
        start, stop = window(sim)
        if trace.contact[(trace.t >= start) & (trace.t < stop), 0].any():
            return sim, trace, summary
    pytest.fail("the blinded robot touched no wall in the fault window of any seed tried")


def test_obstacle_faulty_robot_is_excluded_after_a_collision_and_reenters_after_the_fault(
    obstacle_fault_run,
):
    sim, trace, summary = obstacle_fault_run
    start, stop = window(sim)
    begun = [iv for iv in summary["robots"][0]["excluded_intervals"] if start <= iv[0] < stop]
    assert begun
    k = int(np.searchsorted(trace.t, begun[0][0]))
    assert trace.contact[k - 3 : k + 1, 0].any()  # excluded by a chassis contact (F_oaf)
    # the "confidence interval" (§6.5.3.2): the sum stays below zero after the fault ended, at
    # least as long as F_oaf = 50·2^(−Δt/100) takes to fall under the largest F_success (30)
    end = begun[-1][1]
    contact = trace.contact[:, 0]
    onsets = trace.t[1:][contact[1:] & ~contact[:-1]]  # each one an F_oaf failure
    last = onsets[onsets < end].max()
    assert stop < end < summary["sim_time_s"]
    assert end - last >= TABLE6.avoidance_failure.t_half * math.log2(50.0 / 30.0)
    no_bids_while_excluded(trace)
    # back in the allocation once the sum is ≥ 0: it answers requests or manages a task again
    after = trace.t >= end
    acted = trace.responses[:, 0] + trace.managed[:, 0]
    assert acted[after][-1] > acted[after][0]


# -- the shipped scenarios ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "path", sorted(glob.glob(str(SCENARIOS / "fault_*.toml"))), ids=lambda p: Path(p).stem
)
def test_shipped_fault_scenarios_load_with_the_thesis_fault_window(path):
    sc = load_scenario(path)
    (spec,) = sc.faults
    assert (spec.robot, spec.start, spec.stop) == (0, 1000.0, 2000.0)  # Tables 19, 21, 23
    assert sc.allocation.fitness == "table6" and sc.run.duration == 3600.0
    assert sc.swarm.count == 5 and sc.swarm.start == "center"
    if spec.kind == "motor_degradation" and spec.wheel == "both":
        assert spec.magnitude == pytest.approx(0.1)  # Table 23: 10 % speed
