"""The market-based task allocation protocol (§4.2.2), scripted without physics.

A small harness moves point robots straight at their planner's goal and runs the real
TaskManager and Medium, so every check below is an outcome of the protocol itself.
"""

from __future__ import annotations

import dataclasses
import typing

import numpy as np
import pytest

from controllers.planner import auction
from controllers.planner.auction import (
    HANDLERS,
    ROLE_STEPS,
    Phase,
    Role,
    TaskAllocator,
    draw_clock_offsets,
    observe_all,
    step_all,
)
from controllers.planner.roles.state import Market
from mjswarm.comms import Medium
from mjswarm.messages import (
    Packet,
    ReleaseCommandPacket,
    ReportStatus,
    TaskAcknowledgePacket,
    TaskReportPacket,
    TaskRequestPacket,
    TaskResponsePacket,
    make_message,
)
from mjswarm.perceptions import Perceptions
from mjswarm.scenario import AllocationConfig, CommsConfig, TasksConfig, TaskSpec
from mjswarm.tasks import TaskManager
from mjswarm.types import Perception, RobotDetections, TargetDetection

DT = 0.1
PSR = 10.0
_NO_POINTS = np.zeros((0, 3))  # an obstacle sensor that sees nothing
SYNC2 = TaskSpec(kind="sync", subtasks=(TaskSpec(count=2, execution_time=5.0),))
CFG = AllocationConfig(fitness="table6", clock_offset_spread=0.0)
COMMS = CommsConfig(range=50.0)


def detection(src, position) -> TargetDetection:
    return TargetDetection(
        src.task_id,
        src.root_id,
        src.kind,
        src.sensor_type,
        src.kappa,
        src.execution_time,
        src.order,
        src.ready,
        src.position,
        float(np.linalg.norm(src.position[:2] - position[:2])),
    )


class World:
    """Point robots, real tasks and medium; robots drive at ``speed`` m/s towards their goal."""

    def __init__(
        self,
        specs,
        robots,
        *,
        types=None,
        offsets=None,
        config=CFG,
        comms=COMMS,
        speed=2.5,
        lock_faulty=(),
        has_unit=None,
        seed=0,
        together=False,
    ):
        n = len(robots)
        self.together = together  # step every planner in one pass (step_all), else one by one
        self.tm = TaskManager(
            TasksConfig(specs=specs, deployment="fixed"),
            100.0,
            np.random.default_rng(seed),
            lambda rng: np.zeros(3),
        )
        self.medium = Medium(comms, np.random.default_rng(seed + 1))
        self.pos = np.array([[x, y, 0.0] for x, y in robots], dtype=float)
        self.types = np.zeros(n, int) if types is None else np.asarray(types)
        offsets = np.zeros(n) if offsets is None else offsets
        self.speed = np.full(n, speed) if np.isscalar(speed) else np.asarray(speed, float)
        self.has_unit = np.ones(n, bool) if has_unit is None else np.asarray(has_unit)
        self.lock_faulty = set(lock_faulty)  # robots whose target-lock unit is faulty
        self.robots = [
            TaskAllocator(
                i,
                int(self.types[i]),
                config,
                np.random.default_rng(seed + 10 + i),
                offsets[i],
                communication_range=comms.range,
            )
            for i in range(n)
        ]
        self.t = 0.0
        self.blocked: set[int] = set()  # robots whose physical situation reports them stuck
        self.beside_obstacle: set[int] = set()  # robots whose obstacle sensor sees points
        self.beside_steep: set[int] = set()  # robots that see terrain too steep to climb
        self.beside_robot: set[int] = set()  # robots whose robot detector sees a robot 3 m off
        self.touching: set[int] = set()  # robots whose bump sensor fires (chassis contact)
        self.outboxes = [[] for _ in range(n)]
        self.events, self.sent = [], []  # task events; (t, sender, packet)
        self.outputs = []

    def tick(self, inject=None):
        self.t += DT
        inboxes = self.medium.deliver(self.t, self.outboxes, self.pos, self.has_unit)
        for i, msgs in (inject or {}).items():
            inboxes[i] = list(inboxes[i]) + list(msgs)
        sources = self.tm.sources()
        engaged, self.outboxes, self.outputs = [], [], []
        perceptions = [self.perception(i, sources) for i in range(len(self.robots))]
        for planner, perception in zip(self.robots, perceptions, strict=True):
            planner.observe(perception, coverage=0.6)
        if self.together:
            blocked = [i in self.blocked for i in range(len(self.robots))]
            outputs = step_all(self.robots, perceptions, inboxes, blocked)
        else:
            outputs = [
                planner.step(perception, inboxes[i], blocked=i in self.blocked)
                for i, (planner, perception) in enumerate(
                    zip(self.robots, perceptions, strict=True)
                )
            ]
        for i, out in enumerate(outputs):
            self.outputs.append(out)
            self.outboxes.append(list(out.outbox))
            self.sent += [(self.t, i, m.packet()) for m in out.outbox]
            engaged.append(out.engaged_task)
            if out.goal is not None and not out.hold:
                step = out.goal[:2] - self.pos[i, :2]
                d = np.linalg.norm(step)
                if d > 1e-9:
                    self.pos[i, :2] += step / d * min(d, self.speed[i] * DT)
        self.events += self.tm.step(self.t, DT, self.pos, self.types, engaged)

    def perception(self, i, sources):
        """Robot ``i``'s perception now: its position and the (sub)tasks within PSR."""
        seen = tuple(
            detection(s, self.pos[i])
            for s in sources
            if np.linalg.norm(s.position[:2] - self.pos[i, :2]) <= PSR
        )
        return Perception(
            i,
            self.t,
            self.pos[i].copy(),
            0.0,
            np.array([1.0, 0, 0]),
            np.zeros(3),
            np.array([0, 0, 1.0]),
            int(self.types[i]),
            bool(self.has_unit[i]),
            targets=seen,
            obstacle_points=(
                self.pos[i][None] + [[1.0, 0.0, 0.0]] if i in self.beside_obstacle else _NO_POINTS
            ),
            steep_points=(
                self.pos[i][None] + [[0.0, 2.0, 0.5]] if i in self.beside_steep else _NO_POINTS
            ),
            robots=(
                RobotDetections.of((99, self.pos[i] + [3.0, 0.0, 0.0], 3.0))
                if i in self.beside_robot
                else RobotDetections.of()
            ),
            chassis_contact=i in self.touching,
            target_lock_ok=i not in self.lock_faulty,
        )

    def run(self, seconds, until=None):
        for _ in range(round(seconds / DT)):
            self.tick()
            if until is not None and until(self):
                return True
        return False

    def packets(self, cls, sender=None):
        return [
            (t, i, p)
            for t, i, p in self.sent
            if isinstance(p, cls) and (sender is None or i == sender)
        ]

    def roots_done(self):
        return [e for e in self.events if e.kind == "complete" and e.task_id == e.root_id]


def sync_at(x, y, spec=SYNC2):
    return dataclasses.replace(spec, positions=((x, y),))


def test_two_robots_complete_a_sync_task_through_the_auction_with_unsynchronised_clocks():
    w = World([sync_at(50, 50)], [(45, 50), (50, 85)], offsets=np.array([4.0, -3.0]))
    assert w.run(120.0, until=lambda w: w.roots_done())
    assert w.tm.completed.tolist() == [1, 1]
    assert w.robots[0].stats["managed"] == 1 and w.robots[1].stats["allocated"] == 1
    assert [p.requested_fitness for _t, _i, p in w.packets(TaskRequestPacket)] == [0.0]
    ((t_ack, _, ack),) = w.packets(TaskAcknowledgePacket, sender=0)
    assert ack.worker_id == 1
    # TAP times are on the manager's clock (offset +4 s)
    assert ack.acknowledge_time == pytest.approx(t_ack + 4.0)
    w.run(1.0)  # the robots notice the task is gone and are released
    assert all(r.role == Role.FREE for r in w.robots)
    assert w.robots[0].fitness.targets_reached == w.robots[1].fitness.targets_reached == 1


def test_uncorrelated_task_is_executed_alone_without_messages():
    w = World([TaskSpec(execution_time=4.0, positions=((20.0, 20.0),))], [(15, 20), (20, 25)])
    assert w.run(30.0, until=lambda w: w.roots_done())
    assert w.tm.completed.sum() == 1 and w.medium.messages_sent.sum() == 0


def test_trp_expires_and_is_reannounced_with_lower_fitness_until_the_timeout():
    cfg = dataclasses.replace(
        CFG, trp_expiration=2.0, fitness_decrement=1.5, request_timeout=8.0, avoid_time=30.0
    )
    w = World([sync_at(50, 50)], [(45, 50), (5, 5)], config=cfg)  # robot 1 is out of range (> 50 m)
    w.run(20.0)
    trps = w.packets(TaskRequestPacket, sender=0)
    assert [round(t, 1) for t, _i, _p in trps] == [0.1, 2.1, 4.1, 6.1]
    assert [p.requested_fitness for _t, _i, p in trps] == [0.0, -1.5, -3.0, -4.5]
    assert len({p.packet_id for _t, _i, p in trps}) == 4
    assert all(p.expiration_time == pytest.approx(p.request_time + 2.0) for _t, _i, p in trps)
    # after the request timeout the manager releases the task and keeps away from it
    assert w.robots[0].role == Role.FREE and not w.roots_done()
    assert w.robots[0].fitness.communication_failures == 0


@pytest.mark.parametrize(
    ("stuck", "sees", "failures"),
    [
        (True, "obstacle", 0),
        (True, "steep", 0),
        (True, "robot", 0),
        (False, "obstacle", 1),
        (True, None, 1),
        (False, None, 1),
    ],
)
def test_a_blocked_worker_is_not_punished_like_a_slow_one(stuck, sees, failures):
    # Robot 1 is acknowledged but cannot reach its subtask within the arrival timeout. Blocked
    # (its physical situation reports it stuck while it senses an obstacle, steep terrain or
    # another robot) it gave up an unreachable task: no failure. Moving but slow, or stuck in
    # the open, where nothing but its own motors holds it (a motor fault, §6.5.3.3), it
    # failed: a communication failure.
    cfg = dataclasses.replace(CFG, arrival_timeout=10.0)
    w = World([sync_at(50, 50)], [(45, 50), (50, 80)], config=cfg, speed=[2.5, 0.3])
    if stuck:
        w.blocked.add(1)
    if sees == "obstacle":
        w.beside_obstacle.add(1)
    elif sees == "steep":
        w.beside_steep.add(1)
    elif sees == "robot":
        w.beside_robot.add(1)
    w.run(20.0)
    assert w.robots[1].stats["allocated"] == 1 and not w.roots_done()
    assert w.robots[1].role == Role.FREE
    assert w.robots[1].fitness.communication_failures == failures


def test_a_worker_stuck_against_an_obstacle_it_cannot_sense_is_blocked_not_slow():
    # §6.5.3.2: robot 1's obstacle sensor is dead, so on its way it runs into an obstacle it
    # never saw and is held there. Only its bump sensor finds the obstacle; the crash is its
    # obstacle-avoidance failure (F_oaf), and the missed arrival is no communication failure.
    # The same stall with the bump sensor silent is a slow robot's: one failure.
    outcomes = []
    for touching in (True, False):
        cfg = dataclasses.replace(CFG, arrival_timeout=10.0)
        w = World([sync_at(50, 50)], [(45, 50), (50, 80)], config=cfg, speed=[2.5, 0.3])
        assert w.run(10.0, until=lambda w: w.robots[1].role == Role.WORKER)
        w.blocked.add(1)
        if touching:
            w.touching.add(1)
        w.run(15.0)
        r1 = w.robots[1]
        assert r1.stats["allocated"] == 1 and r1.role == Role.FREE and not w.roots_done()
        outcomes.append((r1.fitness.communication_failures, r1.fitness.avoidance_failures))
    assert outcomes == [(0, 1), (1, 0)]


def test_negative_fitness_robot_neither_bids_nor_is_acknowledged():
    w = World([sync_at(50, 50)], [(45, 50), (50, 58), (50, 90)])
    w.robots[1].fitness.communication_failure(
        0.0
    )  # robot 1 (nearest candidate) is punished: F_cff = 50
    assert w.run(150.0, until=lambda w: w.roots_done())
    assert not w.packets(TaskResponsePacket, sender=1)
    assert [p.worker_id for _t, _i, p in w.packets(TaskAcknowledgePacket)] == [2]
    assert w.tm.completed.tolist() == [1, 0, 1]


def test_a_candidate_whose_fitness_fell_below_zero_since_it_answered_declines_the_subtask():
    # §6.5.3: a robot with F_success − F_failure < 0 takes no part in allocation. Robot 1
    # answers the TRP, then fails (an obstacle avoidance failure, say) before the acknowledge
    # comes: it must decline it, not become a worker, and gain no communication failure.
    w = World([sync_at(50, 50)], [(45, 50), (50, 58)])
    w.run(10.0, until=lambda w: w.packets(TaskResponsePacket, sender=1))
    r1 = w.robots[1]
    assert r1.role == Role.CANDIDATE
    r1.fitness.communication_failure(r1.now)  # F_cff = 50: net fitness < 0 from now
    w.run(5.0, until=lambda w: w.packets(TaskAcknowledgePacket))
    ((_t, _i, ack),) = w.packets(TaskAcknowledgePacket)
    assert ack.worker_id == 1
    w.run(1.0, until=lambda w: w.packets(TaskReportPacket, sender=1))
    ((_t, _i, rep),) = w.packets(TaskReportPacket, sender=1)
    assert rep.status == int(ReportStatus.ERROR) and rep.source_id == ack.source_id
    assert r1.role == Role.FREE and r1.stats["allocated"] == 0
    assert r1.fitness.communication_failures == 1  # only the one injected above


def test_manager_never_acknowledges_a_response_with_negative_net_fitness():
    w = World([sync_at(50, 50)], [(45, 50)])
    w.tick()
    ((_t, _i, trp),) = w.packets(TaskRequestPacket)
    d_fit = w.robots[0].fitness.distance(10.0)
    bad = TaskResponsePacket(
        trp.packet_id, 7, 0, 0, 0.1, -d_fit - 1.0, (50.0, 60.0, 0.0)
    )  # net = -1
    w.tick(inject={0: [make_message(bad, 7, 1, to=0)]})
    w.run(2.5)
    assert not w.packets(TaskAcknowledgePacket)
    assert [p.requested_fitness for _t, _i, p in w.packets(TaskRequestPacket)] == [
        0.0,
        -2.0,
    ]  # re-announced
    ok = TaskResponsePacket(trp.packet_id + 0, 8, 0, 0, 2.2, -d_fit + 1.0, (50.0, 60.0, 0.0))
    second = w.packets(TaskRequestPacket)[-1][2]
    w.tick(
        inject={0: [make_message(dataclasses.replace(ok, packet_id=second.packet_id), 8, 1, to=0)]}
    )
    w.run(2.5)
    assert [p.worker_id for _t, _i, p in w.packets(TaskAcknowledgePacket)] == [8]


def test_worker_answers_one_request_and_never_holds_two_acknowledgements():
    far = TaskSpec(
        kind="sync", subtasks=(TaskSpec(count=2, execution_time=5.0),), positions=((80.0, 50.0),)
    )
    w = World([sync_at(20, 50), far], [(15, 50), (85, 50), (50, 50)])
    w.run(0.4)  # both managers announce; robot 2 hears both and answers one
    responses = w.packets(TaskResponsePacket, sender=2)
    assert len(responses) == 1
    chosen = responses[0][2].manager_id
    other = 1 - chosen
    other_trp = next(p for _t, i, p in w.packets(TaskRequestPacket) if i == other)
    # a forged acknowledge from the other manager is refused with an error report
    forged = TaskAcknowledgePacket(
        999,
        other_trp.packet_id,
        other,
        2,
        w.t,
        w.t + 60.0,
        other_trp.source_id,
        other_trp.task_position,
    )
    w.tick(inject={2: [make_message(forged, other, 99, to=2)]})
    refusals = [p for _t, i, p in w.packets(TaskReportPacket, sender=2) if p.manager_id == other]
    assert [p.status for p in refusals] == [ReportStatus.ERROR]
    assert w.robots[2].manager_of == chosen
    w.run(60.0, until=lambda w: len(w.roots_done()) == 1)
    assert w.robots[2].manager_of in (None, chosen)
    assert w.robots[2].stats["allocated"] == 1
    assert sum(2 in r.team for r in w.robots) <= 1


def test_a_busy_swarm_never_commits_a_worker_to_two_managers():
    specs = [sync_at(x, y) for x, y in ((20, 20), (50, 50), (80, 80), (20, 80))]
    robots = [(15, 20), (55, 50), (80, 75), (20, 75), (50, 20), (50, 80), (80, 20)]
    w = World(
        specs, robots, offsets=draw_clock_offsets(AllocationConfig(), 7, np.random.default_rng(2))
    )
    for _ in range(1500):
        w.tick()
        teams = [r.team for r in w.robots]
        members = [x for team in teams for x in team]
        assert len(members) == len(set(members))
        for r in w.robots:
            if r.role == Role.WORKER:
                assert (
                    r.robot_id in teams[r.manager_of] or w.robots[r.manager_of].role != Role.MANAGER
                )
    assert len(w.roots_done()) == 4


def test_lock_fault_on_an_allocated_task_is_a_communication_failure_and_is_reallocated():
    # Table 19: robot 1 cannot lock onto tasks allocated to it
    w = World([sync_at(50, 50)], [(45, 50), (50, 56), (50, 95)], lock_faulty={1})
    assert w.run(200.0, until=lambda w: w.roots_done())
    r1 = w.robots[1]
    assert r1.fitness.communication_failures == 1 and r1.stats["responses"] == 1
    assert r1.fitness.net < 0.0  # as of its last tick
    assert w.tm.completed.tolist() == [1, 0, 1]
    assert [p.worker_id for _t, _i, p in w.packets(TaskAcknowledgePacket)] == [1, 2]


def test_a_lock_faulty_worker_given_a_spare_subtask_reports_that_subtask_and_is_released():
    # three leaves: the manager takes one and hands robot 1 a spare subtask, not the one its
    # TRP asked for; robot 1 cannot lock it (§6.5.3.1), and its error report must name the
    # subtask it was given, so the manager releases the team at once (not after 5 s silence)
    sync3 = TaskSpec(kind="sync", subtasks=(TaskSpec(count=3, execution_time=5.0),))
    w = World([sync_at(50, 50, sync3)], [(45, 50), (50, 58), (51, 58)], lock_faulty={1})
    w.run(20.0, until=lambda w: any(p.worker_id == 1 for _t, _i, p in w.packets(TaskReportPacket)))
    ((t_ack, _, ack),) = [
        (t, i, p) for t, i, p in w.packets(TaskAcknowledgePacket) if p.worker_id == 1
    ]
    ((t_rep, _, rep),) = [(t, i, p) for t, i, p in w.packets(TaskReportPacket) if p.worker_id == 1]
    assert rep.source_id == ack.source_id and rep.status == int(ReportStatus.ERROR)
    w.run(3.0)
    released = [t for t, _i, p in w.packets(ReleaseCommandPacket) if p.worker_id == 1]
    assert released and released[0] - t_rep < 1.0


def test_worker_that_cannot_reach_the_task_in_time_fails_and_is_released():
    cfg = dataclasses.replace(CFG, arrival_timeout=10.0)
    w = World(
        [sync_at(50, 50)], [(45, 50), (50, 80)], config=cfg, speed=[2.5, 0.25]
    )  # §6.5.3.3: 10 % speed
    w.run(20.0)
    assert w.robots[1].fitness.communication_failures == 1
    assert all(r.role in (Role.FREE, Role.MANAGER) for r in w.robots) and not w.roots_done()
    assert w.robots[1].role == Role.FREE


def test_sequential_task_is_executed_in_order_through_the_protocol():
    seq = TaskSpec(
        kind="sequential",
        subtasks=(TaskSpec(execution_time=3.0), TaskSpec(execution_time=3.0)),
        positions=((50.0, 50.0),),
    )
    w = World([seq], [(45, 50), (50, 75)])
    assert w.run(120.0, until=lambda w: w.roots_done())
    leaf_done = [e for e in w.events if e.kind == "complete" and e.task_id != e.root_id]
    assert len(leaf_done) == 2 and leaf_done[1].time - leaf_done[0].time == pytest.approx(
        3.0, abs=0.3
    )
    assert w.tm.completed.tolist() == [1, 1]


def test_two_managers_of_the_same_task_settle_on_one():
    w = World([sync_at(50, 50)], [(45, 50), (55, 50)])
    assert w.run(60.0, until=lambda w: w.roots_done())
    assert w.tm.completed.tolist() == [1, 1]
    acks = w.packets(TaskAcknowledgePacket)
    assert len(acks) == 1 and acks[0][1] == 0  # the lower id keeps the task


def test_robot_without_a_comm_unit_does_uncorrelated_tasks_only():
    specs = [sync_at(50, 50), TaskSpec(execution_time=2.0, positions=((20.0, 20.0),))]
    w = World(specs, [(45, 50), (20, 25)], has_unit=[False, False])
    w.run(40.0)
    assert w.tm.completed.tolist() == [0, 1] and w.medium.messages_sent.sum() == 0


def test_nested_task_is_allocated_and_completed_through_the_protocol():
    # R = t1 -> (t2 <-> t3): the manager requests robots for every subtask it senses
    nested = TaskSpec(
        kind="sequential",
        subtasks=(
            TaskSpec(execution_time=2.0),
            TaskSpec(kind="sync", subtasks=(TaskSpec(count=2, execution_time=2.0),)),
        ),
        positions=((50.0, 50.0),),
    )
    w = World([nested], [(45, 50), (50, 70), (70, 50)])
    assert w.run(150.0, until=lambda w: w.roots_done())
    assert sorted(w.tm.completed.tolist()) == [1, 1, 1]
    assert len(w.packets(TaskAcknowledgePacket)) == 2


def test_protocol_completes_tasks_over_a_lossy_medium():
    lossy = CommsConfig(range=50.0, loss=0.3)
    specs = [sync_at(30, 50), sync_at(70, 50)]
    w = World(specs, [(25, 50), (50, 50), (75, 50), (50, 40)], comms=lossy, seed=4)
    assert w.run(400.0, until=lambda w: len(w.roots_done()) == 2)
    assert w.medium.dropped["loss"] > 0
    assert w.tm.completed.sum() == 4


def test_same_seed_gives_the_same_allocation():
    def history(seed):
        w = World(
            [sync_at(30, 50), sync_at(70, 50)],
            [(25, 50), (50, 50), (75, 50)],
            comms=CommsConfig(range=50.0, loss=0.2),
            seed=seed,
        )
        w.run(60.0)
        return [(round(e.time, 6), e.kind, e.task_id, e.robots) for e in w.events], len(w.sent)

    assert history(7) == history(7)


def test_a_swarm_stepped_in_one_pass_allocates_as_its_robots_stepped_alone():
    def history(together):
        w = World(
            [sync_at(30, 50), sync_at(70, 50), sync_at(50, 80)],
            [(25, 50), (50, 50), (75, 50), (50, 75), (40, 60)],
            comms=CommsConfig(range=50.0, loss=0.2),
            offsets=draw_clock_offsets(AllocationConfig(), 5, np.random.default_rng(2)),
            seed=3,
            together=together,
        )
        w.run(90.0)
        events = [(round(e.time, 6), e.kind, e.task_id, e.robots) for e in w.events]
        return events, w.sent, [r.stats for r in w.robots]

    alone = history(False)
    assert alone == history(True)
    assert any(kind == "complete" for _t, kind, _task, _robots in alone[0])


def test_robots_with_nothing_to_do_are_not_stepped_and_that_changes_nothing(monkeypatch):
    def history():
        w = World(
            [sync_at(30, 50), sync_at(70, 50)],
            [(25, 50), (50, 50), (75, 50), (50, 30)],
            comms=CommsConfig(range=50.0, loss=0.2),
            offsets=draw_clock_offsets(AllocationConfig(), 4, np.random.default_rng(5)),
            together=True,
        )
        w.run(60.0)
        events = [(round(e.time, 6), e.kind, e.task_id, e.robots) for e in w.events]
        rngs = [r.rng.bit_generator.state for r in w.robots]
        goals = [None if o.goal is None else o.goal.tolist() for o in w.outputs]
        return events, w.sent, [r.stats for r in w.robots], rngs, goals

    ticks = []
    tick = TaskAllocator._tick
    monkeypatch.setattr(TaskAllocator, "_tick", lambda r, *a: ticks.append(1) or tick(r, *a))
    skipping = history()
    stepped_some = len(ticks)
    monkeypatch.setattr(auction, "_busy", lambda allocators, *_: [True] * len(allocators))
    assert history() == skipping  # every robot stepped every tick: the same run
    assert stepped_some < 0.8 * (len(ticks) - stepped_some)


def test_a_free_robot_with_nothing_to_do_keeps_its_state_but_reads_its_clock():
    planner = TaskAllocator(0, 0, CFG, np.random.default_rng(0), clock_offset=0.25)
    rng = planner.rng.bit_generator.state
    outputs = []
    for k in range(1, 6):
        p = standing(0.1 * k)
        planner.observe(p, 0.2)
        outputs.append(planner.step(p, ()))
        # this tick's clock and sensing
        assert planner.now == p.time + 0.25 and planner.position.tolist() == p.position.tolist()
    assert all(out is outputs[0] for out in outputs)  # the same idle output
    assert outputs[0].goal is None and outputs[0].role == "free" and outputs[0].outbox == ()
    assert planner.role == Role.FREE and planner.auction.market == Market()
    assert planner.rng.bit_generator.state == rng  # nothing drawn


def standing(t: float) -> Perception:
    """Robot 0 at the origin at time ``t`` s, facing +x, seeing nothing."""
    return Perception(
        0, t, np.zeros(3), 0.0, np.array([1.0, 0, 0]), np.zeros(3), np.array([0, 0, 1.0]), 0, True
    )


def test_free_output_is_reused_only_while_nothing_is_sent_and_the_terms_are_unchanged():
    planner = TaskAllocator(0, 0, CFG, np.random.default_rng(0))

    def step(t, coverage, inbox=()):
        planner.observe(standing(t), coverage)
        return planner.step(standing(t), inbox)

    first = step(0.1, 0.2)
    again = step(0.2, 0.2)
    assert again is first and again.outbox == () and again.role == "free"
    changed = step(0.3, 0.25)
    assert changed is not first and changed.fitness == planner.fitness.terms
    assert changed.fitness != first.fitness
    # an unexpected acknowledge is refused with a report: a new output carrying it
    tap = TaskAcknowledgePacket(5, 6, 7, 0, 0.3, 9.0, 11, (1.0, 2.0, 0.0))
    refused = step(0.4, 0.25, (make_message(tap, 7, 1, to=0),))
    assert refused is not changed and len(refused.outbox) == 1
    assert step(0.5, 0.25) is not refused


def test_a_free_robot_answers_the_best_of_its_buffered_requests_with_one_draw_each():
    planner = TaskAllocator(0, 0, CFG, np.random.default_rng(3))
    trps = [
        TaskRequestPacket(
            100 + k,
            10 + k,
            0,
            0,
            1,
            20 + k,
            20 + k,
            0.1,
            60.0,
            0.0,
            -100.0,
            (0.0, 0.0, 0.0),
            50.0,
            (float(x), 0.0, 0.0),
        )
        for k, x in enumerate((30.0, 5.0, 12.0))
    ]
    inbox = tuple(make_message(trp, trp.own_id, 1) for trp in trps)
    outs = []
    for k in range(4):
        planner.observe(standing(0.1 * (k + 1)), 0.5)
        outs.append(planner.step(standing(0.1 * (k + 1)), inbox if k == 0 else ()))
    sent = [m.packet() for out in outs for m in out.outbox]
    assert [type(s) for s in sent] == [TaskResponsePacket] and sent[0].packet_id == 101  # nearest
    reference = np.random.default_rng(3)
    reference.random(3)  # one tie-break draw per buffered request, nothing else
    assert planner.rng.bit_generator.state == reference.bit_generator.state


def test_every_protocol_packet_has_a_handler_and_every_busy_role_a_tick():
    assert set(HANDLERS) == set(typing.get_args(Packet))
    assert set(ROLE_STEPS) == set(Role) - {Role.FREE}  # a free robot is stepped after any role


def test_roles_hold_a_lock_only_when_they_go_somewhere_and_phases_only_move_forward():
    specs = [sync_at(x, y) for x, y in ((20, 20), (50, 50), (80, 80))]
    robots = [(15, 20), (55, 50), (80, 75), (50, 20), (50, 80)]
    w = World(
        specs, robots, offsets=draw_clock_offsets(AllocationConfig(), 5, np.random.default_rng(4))
    )
    last = [(None, Phase.NONE)] * len(robots)  # (lock, phase) per robot
    roles_seen = set()
    for _ in range(900):
        w.tick()
        for i, r in enumerate(w.robots):
            s = r.auction
            roles_seen.add(s.role)
            locked = s.role in (Role.SOLO, Role.MANAGER, Role.WORKER)
            assert (s.lock is not None) == locked
            assert (s.phase != Phase.NONE) <= (s.role in (Role.MANAGER, Role.WORKER))
            if s.lock is not None and s.lock is last[i][0]:
                assert s.phase >= last[i][1] or s.role == Role.SOLO
            last[i] = (s.lock, s.phase)
    assert {Role.CANDIDATE, Role.MANAGER, Role.WORKER} <= roles_seen
    assert len(w.roots_done()) >= 2


def test_a_bump_is_an_obstacle_crash_only_with_no_detected_robot_within_1_2_m():
    seen = {}

    class Fitness:  # what the swarm's fitness is told
        def update(self, rows, t, sensed, contact, coverage):
            seen.update(rows=rows, t=t, sensed=sensed, contact=contact, coverage=coverage)

    def robot(i: int, bump: bool, others: tuple[float, ...], points: int = 0) -> Perception:
        p = standing(2.0)
        robots = RobotDetections.of(*((9, np.zeros(3), d) for d in others))
        return dataclasses.replace(
            p, robot_id=i, chassis_contact=bump, robots=robots, obstacle_points=np.ones((points, 3))
        )

    given = Perceptions.of(
        [
            robot(0, True, ()),  # nothing near: an obstacle
            robot(1, True, (3.0, 1.0)),  # a robot 1 m away: what it hit
            robot(2, True, (3.0, 1.2)),  # none nearer than 1.2 m
            robot(3, False, (0.5,), points=4),  # no bump; its obstacle sensor sees points
        ]
    )
    batch = dataclasses.replace(given)  # the same columns, no per-robot object built yet
    at = np.array([3, 2, 1, 0])
    observe_all(Fitness(), np.arange(4), np.array([0.0, 0.5, -0.5, 1.0]), batch, np.ones(4), at)
    assert seen["contact"].tolist() == [False, True, False, True]
    assert seen["sensed"].tolist() == [True, False, False, False]
    assert seen["t"].tolist() == [2.0, 2.5, 1.5, 3.0]  # each robot's own clock
    assert batch._objects is None  # read from the columns: no per-robot object built
