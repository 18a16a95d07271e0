"""The communication medium (thesis §5.4, §4.2.1).

Every tick the medium takes each robot's outbox and delivers its messages to the robots within
the sender's communication range that have a communication unit: explicit messages to their
addressee only, broadcasts to all. By default it is perfect and unbounded, as the thesis
assumes (§5.4); :class:`~mjswarm.scenario.CommsConfig` takes it beyond that: a loss probability
per message and receiver, a latency (s), a bandwidth cap (messages a robot may transmit per
tick; the rest wait in its transmit queue), corruption (a corrupted copy fails its checksum and
is dropped on reception) and blocking by obstacles/terrain through a ``blocked`` callable.

Range, blocking and the receiver set are fixed when a message is transmitted; latency only
delays its arrival. Per-robot counters give the communication cost of §1.4.4.
"""

from __future__ import annotations

import dataclasses
from collections import deque
from collections.abc import Callable, Sequence
from typing import NamedTuple

import numpy as np

from mjswarm.messages import AddressingMode, Message
from mjswarm.scenario import CommsConfig

__all__ = ["Medium"]

Blocked = Callable[[np.ndarray, np.ndarray], np.ndarray]
"""``blocked(a (k, 3), b (k, 3)) -> (k,) bool``: True where the segment a→b is obstructed."""


def _corrupt(msg: Message, rng: np.random.Generator) -> Message:
    """A copy of ``msg`` with one data word's bit flipped (the checksum is left as it was)."""
    if not msg.words:
        return dataclasses.replace(msg, message_id=msg.message_id ^ 1)
    i = int(rng.integers(len(msg.words)))
    raw = np.array([msg.words[i]], dtype="<f8").view("<u8")
    raw ^= np.uint64(1) << np.uint64(int(rng.integers(64)))
    words = list(msg.words)
    words[i] = float(raw.view("<f8")[0])
    return dataclasses.replace(msg, words=tuple(words))


class _Batch(NamedTuple):
    """Deliveries routed in one tick, in the order they were routed (sent message, receiver).

    All arrive together at ``arrival`` (s); ``valid`` is each copy's checksum test, made when it
    was routed (a message never changes, so the test gives the same answer on arrival).
    """

    arrival: float
    receivers: np.ndarray  # (k,) int robot index
    messages: np.ndarray  # (k,) object: the Message (a corrupted copy where corrupted)
    sizes: np.ndarray  # (k,) int64 bytes on the wire
    valid: np.ndarray  # (k,) bool


class Medium:
    """Range-, loss-, latency- and bandwidth-limited message delivery between robots.

    ``deliver`` is called once per control tick with the outboxes of the robots' last decision
    and returns each robot's inbox. Counters (per robot, numpy int arrays, sized on the first
    call): ``messages_sent``/``bytes_sent`` (transmitted), ``messages_received``/
    ``bytes_received`` (delivered) and ``dropped`` (name → total count: ``range``, ``no_unit``,
    ``blocked``, ``loss``, ``checksum``).

    At 1,000 robots one broadcast has hundreds of receivers, so deliveries are handled as numpy
    arrays per tick (:class:`_Batch`), never one Python object per (message, receiver) pair.
    """

    def __init__(
        self, config: CommsConfig, rng: np.random.Generator, blocked: Blocked | None = None
    ) -> None:
        self.config = config
        self.rng = rng
        self.blocked = blocked
        self._queues: list[deque[Message]] = []
        self._in_flight: list[_Batch] = []  # in the order they were routed
        self.messages_sent = np.zeros(0, dtype=np.int64)
        self.bytes_sent = np.zeros(0, dtype=np.int64)
        self.messages_received = np.zeros(0, dtype=np.int64)
        self.bytes_received = np.zeros(0, dtype=np.int64)
        self.dropped = {"range": 0, "no_unit": 0, "blocked": 0, "loss": 0, "checksum": 0}

    def _resize(self, n: int) -> None:
        if len(self._queues) == n:
            return
        if len(self._queues) > n:
            raise ValueError(f"the number of robots fell from {len(self._queues)} to {n}")
        grow = n - len(self._queues)
        self._queues.extend(deque() for _ in range(grow))
        for name in ("messages_sent", "bytes_sent", "messages_received", "bytes_received"):
            setattr(
                self, name, np.concatenate([getattr(self, name), np.zeros(grow, dtype=np.int64)])
            )

    def _transmit(
        self, n: int, outboxes: Sequence[Sequence[Message]], has_unit: np.ndarray
    ) -> tuple[list[int], list[Message]]:
        """Move outboxes into transmit queues and pop what each radio sends this tick.

        Returns the senders (robot indices) and the messages sent, in transmit order.
        """
        cap = self.config.bandwidth
        units = has_unit.tolist()
        senders: list[int] = []
        sent: list[Message] = []
        if cap == 0 and not any(self._queues):  # no cap, nothing waiting: outboxes go out whole
            for i in [i for i, out in enumerate(outboxes[:n]) if out]:
                out = outboxes[i]
                if not units[i]:  # no (working) communication unit: nothing leaves this robot
                    self.dropped["no_unit"] += len(out)
                    continue
                senders.extend([i] * len(out))
                sent.extend(out)
        else:
            for i in range(n):
                queue = self._queues[i]
                if i < len(outboxes) and outboxes[i]:
                    queue.extend(outboxes[i])
                if not units[i]:
                    self.dropped["no_unit"] += len(queue)
                    queue.clear()
                    continue
                k = len(queue) if cap == 0 else min(cap, len(queue))
                for _ in range(k):
                    senders.append(i)
                    sent.append(queue.popleft())
        if sent:  # counted together: one numpy call, not two per message
            sizes = [msg.size_bytes for msg in sent]
            self.messages_sent += np.bincount(senders, minlength=n)
            self.bytes_sent += np.bincount(senders, weights=sizes, minlength=n).astype(np.int64)
        return senders, sent

    def deliver(
        self,
        t: float,
        outboxes: Sequence[Sequence[Message]],
        positions: np.ndarray,
        has_unit: np.ndarray,
    ) -> list[list[Message]]:
        """Transmit ``outboxes`` at time ``t`` (s) and return every robot's inbox.

        ``positions`` (n, 3) m and ``has_unit`` (n,) bool are the robots' state now. With zero
        latency a message transmitted now arrives in this call's inboxes.
        """
        positions = np.asarray(positions, dtype=float)
        has_unit = np.asarray(has_unit, dtype=bool)
        n = len(positions)
        self._resize(n)
        senders, sent = self._transmit(n, outboxes, has_unit)
        if sent:
            self._route(t, senders, sent, positions, has_unit)
        return self._arrivals(t, n)

    def _candidates(
        self, senders: np.ndarray, sent: list[Message], n: int, has_unit: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Candidate receivers of every sent message, a (messages, robots) boolean matrix (the
        addressee of an explicit message, every other robot for a broadcast), with the robots
        that have no unit removed and counted as ``no_unit`` drops; and the explicit mask."""
        explicit = np.array([m.mode == AddressingMode.EXPLICIT for m in sent])
        cand = np.zeros((len(sent), n), dtype=bool)
        broadcast = np.flatnonzero(~explicit)
        cand[broadcast] = True
        cand[broadcast, senders[broadcast]] = False
        for row in np.flatnonzero(explicit).tolist():
            j = sent[row].robot_id
            if 0 <= j < n and j != senders[row]:
                cand[row, j] = True
        no_unit = cand & ~has_unit[None, :]
        self.dropped["no_unit"] += int(no_unit.sum())
        cand &= has_unit[None, :]
        return cand, explicit

    def _in_range(self, senders: np.ndarray, positions: np.ndarray) -> np.ndarray:
        """(messages, robots) bool: the robot is within communication range of the sender.

        Distances (m) are computed once per distinct sender (a manager broadcasts one TRP per
        missing robot, all from the same place), as ``np.linalg.norm(..., axis=2)`` did: the
        squares summed x, y, z from left to right (same bits; tests/test_mail_speed.py checks
        it), without numpy's slow reduction over an axis of length 3.
        """
        unique, which = np.unique(senders, return_inverse=True)
        squared = None
        for k in range(positions.shape[1]):
            d = positions[None, :, k] - positions[unique, k][:, None]  # (senders, robots) m
            squared = d * d if squared is None else squared + d * d
        return (np.sqrt(squared) <= self.config.range)[which]

    def _route(
        self,
        t: float,
        senders_list: list[int],
        sent: list[Message],
        positions: np.ndarray,
        has_unit: np.ndarray,
    ) -> None:
        """Fix the receivers of this tick's sent messages (range, blocking, loss, corruption)
        and put the deliveries in flight, to arrive at ``t`` + latency (s)."""
        cfg = self.config
        n = len(positions)
        senders = np.array(senders_list)
        cand, explicit = self._candidates(senders, sent, n, has_unit)
        in_range = self._in_range(senders, positions)
        # An out-of-range addressee is a drop; robots outside a broadcast's range never heard it.
        self.dropped["range"] += int((cand & ~in_range)[explicit].sum())
        cand &= in_range
        rows, cols = np.nonzero(cand)
        if len(rows) and cfg.blocking and self.blocked is not None:
            hit = np.asarray(self.blocked(positions[senders[rows]], positions[cols]), dtype=bool)
            self.dropped["blocked"] += int(hit.sum())
            rows, cols = rows[~hit], cols[~hit]
        if len(rows) and cfg.loss > 0:
            lost = self.rng.random(len(rows)) < cfg.loss
            self.dropped["loss"] += int(lost.sum())
            rows, cols = rows[~lost], cols[~lost]
        corrupt = (
            (self.rng.random(len(rows)) < cfg.corruption)
            if cfg.corruption > 0
            else np.zeros(len(rows), bool)
        )
        if not len(rows):
            return
        k = len(sent)
        messages = np.fromiter(sent, dtype=object, count=k)[rows]
        sizes = np.fromiter((m.size_bytes for m in sent), dtype=np.int64, count=k)[rows]
        valid = np.fromiter((m.valid() for m in sent), dtype=bool, count=k)[rows]
        for j in np.flatnonzero(corrupt).tolist():  # in routing order: the rng draws keep theirs
            copy = _corrupt(messages[j], self.rng)
            messages[j], sizes[j], valid[j] = copy, copy.size_bytes, copy.valid()
        self._in_flight.append(_Batch(t + cfg.latency, cols, messages, sizes, valid))

    def _arrivals(self, t: float, n: int) -> list[list[Message]]:
        """The inboxes of the deliveries due at ``t`` (s): per receiver in routing order."""
        due: list[_Batch] = []
        keep: list[_Batch] = []
        for batch in self._in_flight:
            (keep if batch.arrival > t + 1e-9 else due).append(batch)
        self._in_flight = keep
        if not due:
            return [[] for _ in range(n)]
        receivers = np.concatenate([b.receivers for b in due])
        messages = np.concatenate([b.messages for b in due])
        sizes = np.concatenate([b.sizes for b in due])
        valid = np.concatenate([b.valid for b in due])
        if not valid.all():  # Table 2's checksum: a corrupted message is dropped
            self.dropped["checksum"] += int((~valid).sum())
            receivers, messages, sizes = receivers[valid], messages[valid], sizes[valid]
        if not len(receivers):
            return [[] for _ in range(n)]
        counts = np.bincount(receivers, minlength=n)
        self.messages_received += counts
        self.bytes_received += np.bincount(receivers, weights=sizes, minlength=n).astype(np.int64)
        # Grouped by receiver, keeping the routing order within each inbox.
        flat = messages[np.argsort(receivers, kind="stable")].tolist()
        ends = np.cumsum(counts).tolist()
        return [flat[a:b] for a, b in zip([0, *ends[:-1]], ends, strict=True)]

    def summary(self) -> dict:
        """Communication cost for summary.json: totals and per-robot counts."""
        return {
            "messages_sent": int(self.messages_sent.sum()),
            "bytes_sent": int(self.bytes_sent.sum()),
            "messages_received": int(self.messages_received.sum()),
            "per_robot_messages_sent": self.messages_sent.tolist(),
            "per_robot_bytes_sent": self.bytes_sent.tolist(),
            "dropped": dict(self.dropped),
            "queued": int(sum(len(q) for q in self._queues)),
        }
