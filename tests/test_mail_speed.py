"""The batched medium and the planner's request path give what the per-message code gave.

``Medium`` routes a tick's deliveries as numpy arrays (issue 8); these tests hold it to a plain
per-(message, receiver) reference written like the original: the same inboxes in the same
order, the same counters and drops, the same random draws.
"""

from __future__ import annotations

import dataclasses
import itertools
import math

import numpy as np
import pytest

from controllers.planner.auction import TaskAllocator
from controllers.planner.roles import free
from mjswarm.comms import Medium, _corrupt
from mjswarm.messages import (
    AddressingMode,
    Message,
    ReleaseCommandPacket,
    TaskRequestPacket,
    make_message,
)
from mjswarm.scenario import AllocationConfig, CommsConfig


def blocked(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """A deterministic stand-in for obstacle blocking."""
    return (np.floor(a[:, 0] + b[:, 1]) % 5) == 0


class ReferenceMedium:
    """The medium one message and one receiver at a time (the code before issue 8)."""

    def __init__(self, config, rng, blocked=None):
        self.config, self.rng, self.blocked = config, rng, blocked
        self.queues, self.in_flight = None, []
        self.dropped = {"range": 0, "no_unit": 0, "blocked": 0, "loss": 0, "checksum": 0}

    def deliver(self, t, outboxes, positions, has_unit):
        cfg, n = self.config, len(positions)
        if self.queues is None:
            self.queues = [[] for _ in range(n)]
            self.sent = np.zeros(n, np.int64)
            self.received = np.zeros(n, np.int64)
            self.bytes_received = np.zeros(n, np.int64)
        sent = []
        for i in range(n):
            if i < len(outboxes):
                self.queues[i].extend(outboxes[i])
            if not has_unit[i]:
                self.dropped["no_unit"] += len(self.queues[i])
                self.queues[i].clear()
                continue
            k = len(self.queues[i]) if cfg.bandwidth == 0 else cfg.bandwidth
            sent += [(i, m) for m in self.queues[i][:k]]
            self.sent[i] += len(self.queues[i][:k])
            del self.queues[i][:k]
        pairs = []
        for i, msg in sent:
            if msg.mode == AddressingMode.EXPLICIT:
                if not (0 <= msg.robot_id < n and msg.robot_id != i):
                    continue
                to = [msg.robot_id]
            else:
                to = [j for j in range(n) if j != i]
            for j in to:
                if not has_unit[j]:
                    self.dropped["no_unit"] += 1
                elif np.linalg.norm(positions[j] - positions[i]) > cfg.range:
                    self.dropped["range"] += msg.mode == AddressingMode.EXPLICIT
                else:
                    pairs.append((i, j, msg))
        if pairs and cfg.blocking and self.blocked is not None:
            a = np.array([positions[i] for i, _j, _m in pairs])
            b = np.array([positions[j] for _i, j, _m in pairs])
            hit = self.blocked(a, b)
            self.dropped["blocked"] += int(hit.sum())
            pairs = [p for p, h in zip(pairs, hit, strict=True) if not h]
        if pairs and cfg.loss > 0:
            lost = self.rng.random(len(pairs)) < cfg.loss
            self.dropped["loss"] += int(lost.sum())
            pairs = [p for p, x in zip(pairs, lost, strict=True) if not x]
        if cfg.corruption > 0:
            bad = self.rng.random(len(pairs)) < cfg.corruption
        else:
            bad = [False] * len(pairs)
        for (_i, j, msg), b in zip(pairs, bad, strict=True):
            self.in_flight.append((t + cfg.latency, j, _corrupt(msg, self.rng) if b else msg))
        inboxes = [[] for _ in range(n)]
        keep = []
        for arrival, j, msg in self.in_flight:
            if arrival > t + 1e-9:
                keep.append((arrival, j, msg))
            elif not msg.valid():
                self.dropped["checksum"] += 1
            else:
                inboxes[j].append(msg)
                self.received[j] += 1
                self.bytes_received[j] += msg.size_bytes
        self.in_flight = keep
        return inboxes


def traffic(n: int, ticks: int, rng: np.random.Generator) -> list:
    """(t, outboxes, positions, has_unit) per tick: broadcasts, explicit messages (some to no
    robot or to the sender), bad checksums, robots without a unit, short outbox lists."""
    ids = itertools.count()
    pos = np.column_stack([rng.uniform(0, 60, (n, 2)), np.full(n, 0.1)])
    calls = []
    for k in range(ticks):
        pos = pos + rng.normal(0, 1, (n, 3))
        outboxes = []
        for i in range(n):
            box = []
            for _ in range(rng.poisson(0.5)):
                if rng.random() < 0.6:
                    trp = TaskRequestPacket(
                        1, i, 0, 0, 0, 3, 3, k, k + 2, 0.5, 0.1, (1, 2, 0), 50, (3, 4, 0)
                    )
                    box.append(make_message(trp, i, next(ids)))
                else:
                    to = int(rng.integers(-2, n + 2))
                    rel = ReleaseCommandPacket(2, i, to, 3, k, 1)
                    box.append(make_message(rel, i, next(ids), to=to))
            if rng.random() < 0.05:
                box.append(Message(AddressingMode.BROADCAST, next(ids), -1, (1.0,), 0, i))
            outboxes.append(box)
        if k % 4 == 3:
            outboxes = outboxes[: n // 2]
        calls.append((0.1 * k, outboxes, pos.copy(), rng.random(n) > 0.15))
    return calls


CONFIGS = [
    CommsConfig(),
    CommsConfig(range=math.inf),
    CommsConfig(range=0.0),
    CommsConfig(loss=0.2, latency=0.3, range=30.0),
    CommsConfig(corruption=0.2, latency=0.1),
    CommsConfig(bandwidth=1, loss=0.1),
    CommsConfig(bandwidth=2, corruption=0.3, range=20.0, latency=0.25),
    CommsConfig(blocking=True, loss=0.05, latency=0.2),
]


@pytest.mark.parametrize("config", CONFIGS, ids=str)
@pytest.mark.parametrize("n", [1, 3, 30])
def test_batched_medium_matches_the_per_message_reference(config, n):
    calls = traffic(n, 25, np.random.default_rng(n))
    new = Medium(config, np.random.default_rng(7), blocked)
    ref = ReferenceMedium(config, np.random.default_rng(7), blocked)
    for t, outboxes, positions, has_unit in calls:
        got = new.deliver(t, outboxes, positions, has_unit)
        want = ref.deliver(t, outboxes, positions, has_unit)
        assert got == want  # same messages, same order in every inbox
    assert new.dropped == ref.dropped
    assert new.messages_sent.tolist() == ref.sent.tolist()
    assert new.messages_received.tolist() == ref.received.tolist()
    assert new.bytes_received.tolist() == ref.bytes_received.tolist()
    assert new.rng.bit_generator.state == ref.rng.bit_generator.state


def test_range_test_sums_squares_in_norms_order():
    """The medium's distances are np.linalg.norm's to the bit (x, y, z summed left to right)."""
    rng = np.random.default_rng(0)
    for n, k in [(1, 1), (5, 2), (200, 30)]:
        pos = rng.uniform(0, 100, (n, 3)) * rng.choice([1e-3, 1.0, 1e3], (n, 3))
        senders = rng.integers(0, n, k)
        want = np.linalg.norm(pos[None, :, :] - pos[senders][:, None, :], axis=2)
        for r in np.unique(want)[:: max(1, want.size // 50)]:
            medium = Medium(CommsConfig(range=float(r)), rng)
            assert np.array_equal(medium._in_range(senders, pos), want <= r)


def test_a_free_robot_buffers_a_request_with_its_expiration_on_its_own_clock():
    alloc = TaskAllocator(5, 0, AllocationConfig(), np.random.default_rng(0))
    alloc.now = 10.3
    market = alloc.auction.market
    trp = TaskRequestPacket(1, 2, 0, 0, 0, 3, 3, 12.7, 14.9, 0.5, 0.1, (1, 2, 0), 50, (3, 4, 0))
    free.on_request(alloc, trp)
    assert market.heard == {3: 10.3}
    assert market.sync == {2: 12.7 - 10.3}
    assert market.buffer == [(10.3, alloc.local(2, 14.9), trp)]
    other = dataclasses.replace(trp, requested_type=1, root_id=4)
    free.on_request(alloc, other)  # another type: heard, not buffered
    assert market.heard == {3: 10.3, 4: 10.3} and len(market.buffer) == 1
