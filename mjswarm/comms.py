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


class Medium:
    """Range-, loss-, latency- and bandwidth-limited message delivery between robots.

    ``deliver`` is called once per control tick with the outboxes of the robots' last decision
    and returns each robot's inbox. Counters (per robot, numpy int arrays, sized on the first
    call): ``messages_sent``/``bytes_sent`` (transmitted), ``messages_received``/
    ``bytes_received`` (delivered) and ``dropped`` (name → total count: ``range``, ``no_unit``,
    ``blocked``, ``loss``, ``checksum``).
    """

    def __init__(
        self, config: CommsConfig, rng: np.random.Generator, blocked: Blocked | None = None
    ) -> None:
        self.config = config
        self.rng = rng
        self.blocked = blocked
        self._queues: list[deque[Message]] = []
        self._in_flight: list[
            tuple[float, int, int, Message]
        ] = []  # (arrival t, seq, receiver, msg)
        self._seq = 0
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
    ) -> list[tuple[int, Message]]:
        """Move outboxes into transmit queues and pop what each radio sends this tick."""
        cap = self.config.bandwidth
        sent: list[tuple[int, Message]] = []
        for i in range(n):
            queue = self._queues[i]
            if i < len(outboxes) and outboxes[i]:
                queue.extend(outboxes[i])
            if not has_unit[i]:  # no (working) communication unit: nothing leaves this robot
                self.dropped["no_unit"] += len(queue)
                queue.clear()
                continue
            k = len(queue) if cap == 0 else min(cap, len(queue))
            for _ in range(k):
                msg = queue.popleft()
                sent.append((i, msg))
                self.messages_sent[i] += 1
                self.bytes_sent[i] += msg.size_bytes
        return sent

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
        sent = self._transmit(n, outboxes, has_unit)
        if sent:
            self._route(t, sent, positions, has_unit)
        return self._arrivals(t, n)

    def _route(
        self, t: float, sent: list[tuple[int, Message]], positions: np.ndarray, has_unit: np.ndarray
    ) -> None:
        cfg = self.config
        n = len(positions)
        senders = np.array([i for i, _m in sent])
        # Candidate receivers of every sent message: (messages, robots) boolean matrix.
        cand = np.zeros((len(sent), n), dtype=bool)
        for row, (i, msg) in enumerate(sent):
            if msg.mode == AddressingMode.EXPLICIT:
                if 0 <= msg.robot_id < n and msg.robot_id != i:
                    cand[row, msg.robot_id] = True
            else:
                cand[row, :] = True
                cand[row, i] = False
        no_unit = cand & ~has_unit[None, :]
        self.dropped["no_unit"] += int(no_unit.sum())
        cand &= has_unit[None, :]
        dist = np.linalg.norm(positions[None, :, :] - positions[senders][:, None, :], axis=2)
        in_range = dist <= cfg.range
        explicit = np.array([m.mode == AddressingMode.EXPLICIT for _i, m in sent])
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
        arrival = t + cfg.latency
        for row, col, bad in zip(rows.tolist(), cols.tolist(), corrupt.tolist(), strict=True):
            msg = sent[row][1]
            if bad:
                msg = _corrupt(msg, self.rng)
            self._in_flight.append((arrival, self._seq, col, msg))
            self._seq += 1

    def _arrivals(self, t: float, n: int) -> list[list[Message]]:
        inboxes: list[list[Message]] = [[] for _ in range(n)]
        keep = []
        receivers: list[int] = []
        sizes: list[int] = []
        for item in self._in_flight:
            arrival, _seq, receiver, msg = item
            if arrival > t + 1e-9:
                keep.append(item)
                continue
            if not msg.valid():  # Table 2's checksum: a corrupted message is dropped
                self.dropped["checksum"] += 1
                continue
            inboxes[receiver].append(msg)
            receivers.append(receiver)
            sizes.append(msg.size_bytes)
        if receivers:  # counted together: one numpy call, not two per message
            self.messages_received += np.bincount(receivers, minlength=n)
            per_robot = np.bincount(receivers, weights=sizes, minlength=n)
            self.bytes_received += per_robot.astype(np.int64)
        self._in_flight = keep
        return inboxes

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
