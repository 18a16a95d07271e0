"""Messages (Table 2) and the communication medium (§5.4)."""

import dataclasses

import numpy as np
import pytest

from mjswarm.comms import Medium
from mjswarm.messages import (
    BROADCAST,
    WORD_BYTES,
    AddressingMode,
    ExecuteCommandPacket,
    ReleaseCommandPacket,
    TaskAcknowledgePacket,
    TaskInformPacket,
    TaskReportPacket,
    TaskRequestPacket,
    TaskResponsePacket,
    decode_packet,
    make_message,
)
from mjswarm.scenario import CommsConfig

TRP = TaskRequestPacket(
    7, 2, 0, 0, 3, 11, 10, 12.5, 14.5, 9.25, -2.0, (1.0, 2.0, 0.5), 50.0, (3.0, 4.0, 0.0)
)
PACKETS = [
    TRP,
    TaskResponsePacket(7, 4, 2, 0, 13.0, 4.5, (5.0, 6.0, 0.25)),
    TaskAcknowledgePacket(9, 7, 2, 4, 15.0, 75.0, 11, (3.0, 4.0, 0.0)),
    TaskInformPacket(10, 4, 2, 11, 30.0, True),
    ExecuteCommandPacket(11, 2, 4, 11, 31.0),
    TaskReportPacket(12, 4, 2, 11, 32.0, 2, False),
    ReleaseCommandPacket(13, 2, 4, 10, 60.0, 0),
]


@pytest.mark.parametrize("packet", PACKETS, ids=lambda p: type(p).__name__)
def test_every_packet_survives_a_message_round_trip(packet):
    msg = make_message(packet, sender=2, message_id=5, to=4)
    assert msg.mode == AddressingMode.EXPLICIT and msg.robot_id == 4
    assert msg.valid()
    assert msg.packet() == packet
    assert msg.word_count == len(msg.words) + 2  # Table 2: includes word count and checksum
    assert msg.size_bytes == WORD_BYTES * (3 + msg.word_count)


def test_a_changed_word_fails_the_checksum():
    msg = make_message(TRP, sender=2, message_id=1)
    assert msg.robot_id == BROADCAST and msg.mode == AddressingMode.BROADCAST
    bad = dataclasses.replace(msg, words=msg.words[:3] + (msg.words[3] + 1e-9,) + msg.words[4:])
    assert not bad.valid() and bad.packet() is None
    assert decode_packet((99.0, 1.0)) is None


def _line(n, spacing):
    return np.column_stack([np.arange(n) * spacing, np.zeros(n), np.zeros(n)])


def _broadcast_from(sender, n, k=1):
    boxes = [[] for _ in range(n)]
    boxes[sender] = [make_message(TRP, sender, m) for m in range(k)]
    return boxes


def test_broadcast_reaches_only_robots_in_range_with_a_unit():
    medium = Medium(CommsConfig(range=50.0), np.random.default_rng(0))
    pos = _line(5, 20.0)  # 0, 20, 40, 60, 80 m
    has_unit = np.array([True, True, False, True, True])
    inboxes = medium.deliver(0.0, _broadcast_from(0, 5), pos, has_unit)
    assert [len(b) for b in inboxes] == [0, 1, 0, 0, 0]
    inboxes = medium.deliver(0.1, _broadcast_from(2, 5), pos, has_unit)  # no unit: sends nothing
    assert [len(b) for b in inboxes] == [0] * 5
    assert medium.messages_sent.tolist() == [1, 0, 0, 0, 0]
    assert medium.bytes_sent[0] == make_message(TRP, 0, 0).size_bytes
    assert medium.messages_received.tolist() == [0, 1, 0, 0, 0]


def test_explicit_message_goes_to_its_addressee_only_and_out_of_range_is_dropped():
    medium = Medium(CommsConfig(range=50.0), np.random.default_rng(0))
    pos = _line(4, 20.0)
    boxes = [[make_message(TRP, 0, 1, to=2), make_message(TRP, 0, 2, to=3)], [], [], []]
    inboxes = medium.deliver(0.0, boxes, pos, np.ones(4, bool))
    assert [len(b) for b in inboxes] == [0, 0, 1, 0]
    assert inboxes[2][0].message_id == 1
    assert medium.dropped["range"] == 1


def test_corrupted_messages_are_dropped_by_their_checksum():
    medium = Medium(CommsConfig(range=100.0, corruption=1.0), np.random.default_rng(1))
    pos = _line(3, 10.0)
    inboxes = medium.deliver(0.0, _broadcast_from(0, 3, k=4), pos, np.ones(3, bool))
    assert [len(b) for b in inboxes] == [0, 0, 0]
    assert medium.dropped["checksum"] == 8
    clean = Medium(CommsConfig(range=100.0), np.random.default_rng(1))
    forged = dataclasses.replace(make_message(TRP, 0, 1), checksum=123)
    assert clean.deliver(0.0, [[forged], [], []], pos, np.ones(3, bool)) == [[], [], []]


def _loss_pattern(seed, loss=0.3, ticks=200, n=6):
    medium = Medium(CommsConfig(range=1000.0, loss=loss), np.random.default_rng(seed))
    pos = _line(n, 1.0)
    got = []
    for k in range(ticks):
        inboxes = medium.deliver(0.1 * k, _broadcast_from(k % n, n), pos, np.ones(n, bool))
        got.append(tuple(len(b) for b in inboxes))
    return got, medium


def test_loss_is_seeded_and_drops_the_configured_fraction():
    a, medium = _loss_pattern(seed=3)
    b, _ = _loss_pattern(seed=3)
    c, _ = _loss_pattern(seed=4)
    assert a == b and a != c
    delivered = sum(map(sum, a))
    attempts = 200 * 5
    assert delivered / attempts == pytest.approx(0.7, abs=0.05)
    assert medium.dropped["loss"] == attempts - delivered


def test_latency_delays_delivery():
    medium = Medium(CommsConfig(range=100.0, latency=0.25), np.random.default_rng(0))
    pos = _line(2, 5.0)
    arrivals = []
    for k in range(6):
        boxes = _broadcast_from(0, 2) if k == 0 else [[], []]
        arrivals.append(len(medium.deliver(0.1 * k, boxes, pos, np.ones(2, bool))[1]))
    assert arrivals == [0, 0, 0, 1, 0, 0]  # sent at 0.0 s, arrives in the first tick ≥ 0.25 s


def test_bandwidth_cap_queues_the_excess_for_later_ticks():
    medium = Medium(CommsConfig(range=100.0, bandwidth=2), np.random.default_rng(0))
    pos = _line(2, 5.0)
    counts = [
        len(
            medium.deliver(
                0.1 * k, _broadcast_from(0, 2, k=5) if k == 0 else [[], []], pos, np.ones(2, bool)
            )[1]
        )
        for k in range(4)
    ]
    assert counts == [2, 2, 1, 0]
    assert medium.messages_sent[0] == 5


def test_blocking_drops_obstructed_links_only_when_enabled():
    def wall(a, b):  # a wall at x = 15 m
        return (a[:, 0] - 15.0) * (b[:, 0] - 15.0) < 0

    pos = _line(3, 10.0)  # 0, 10, 20 m
    blocked = Medium(
        CommsConfig(range=100.0, blocking=True), np.random.default_rng(0), blocked=wall
    )
    assert [len(b) for b in blocked.deliver(0.0, _broadcast_from(0, 3), pos, np.ones(3, bool))] == [
        0,
        1,
        0,
    ]
    assert blocked.dropped["blocked"] == 1
    open_air = Medium(
        CommsConfig(range=100.0, blocking=False), np.random.default_rng(0), blocked=wall
    )
    assert [
        len(b) for b in open_air.deliver(0.0, _broadcast_from(0, 3), pos, np.ones(3, bool))
    ] == [0, 1, 1]


def test_a_broadcast_is_checked_and_decoded_once_for_all_its_receivers():
    """Every receiver of a broadcast gets the same Message object: the checksum test and the
    decoded packet are kept on it, and a corrupted copy is judged afresh."""
    msg = make_message(TRP, sender=2, message_id=1)
    first = msg.packet()
    assert first == TRP and msg.packet() is first and msg.valid()
    medium = Medium(CommsConfig(range=50.0), np.random.default_rng(0))
    inboxes = medium.deliver(0.0, [(msg,), (), (), ()], _line(4, 10.0), np.ones(4, bool))
    assert [len(b) for b in inboxes] == [0, 1, 1, 1]
    got = [box[0] for box in inboxes[1:]]
    assert all(m is msg and m.packet() is first for m in got)
    bad = dataclasses.replace(msg, words=(msg.words[0] + 1.0,) + msg.words[1:])
    assert not bad.valid() and bad.packet() is None
