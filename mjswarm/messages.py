"""Messages of the communication medium and the packets of the task allocation protocol.

A :class:`Message` has the structure of thesis Table 2 (§4.2.1):
``<Addressing Mode><Message ID><Robot ID><Word Count><Word1>...<WordN><CS>``. Its data words
carry one packet: the task request (Table 3), task response (Table 4) and task acknowledge
(Table 5) packets, and the execution-phase packets of §4.2.2.5 (arrival inform, execute
command, periodic report, release command). Each word is a float64 (8 bytes); times are in s
on the *sender's* clock (robots are not synchronised, §4.2.2.2), positions in m, ranges in m.

Nothing here imports mujoco: controllers build and read these frozen objects.
"""

from __future__ import annotations

import dataclasses
import struct
import typing
import zlib
from dataclasses import dataclass
from enum import IntEnum

__all__ = [
    "WORD_BYTES",
    "AddressingMode",
    "PacketKind",
    "ReportStatus",
    "ReleaseReason",
    "Message",
    "TaskRequestPacket",
    "TaskResponsePacket",
    "TaskAcknowledgePacket",
    "TaskInformPacket",
    "ExecuteCommandPacket",
    "TaskReportPacket",
    "ReleaseCommandPacket",
    "Packet",
    "make_message",
    "BROADCAST",
]

WORD_BYTES = 8
"""Bytes per word on the wire (every word is a float64)."""

BROADCAST = -1
"""``Message.robot_id`` of a broadcast message (Table 2: Robot ID is meaningful only when explicit)."""

_HEADER_WORDS = 3  # addressing mode, message id, robot id (word count and CS are in word_count)


class AddressingMode(IntEnum):
    """Table 2 addressing modes (§4.2.1)."""

    EXPLICIT = 0
    BROADCAST = 1


class PacketKind(IntEnum):
    """What the first data word of a message says it carries."""

    REQUEST = 1  # Table 3, TRP
    RESPONSE = 2  # Table 4, TRSP
    ACKNOWLEDGE = 3  # Table 5, TAP
    INFORM = 4  # §4.2.2.5 arrival inform, TAIP
    EXECUTE = 5  # §4.2.2.5 execute command
    REPORT = 6  # §4.2.2.5 periodic execution report
    RELEASE = 7  # §4.2.2.5 release command


class ReportStatus(IntEnum):
    """A worker's status in a report (§4.2.2.5)."""

    TRAVELING = 0
    WAITING = 1  # at the subtask, waiting for the execute command
    EXECUTING = 2
    DONE = 3  # the subtask is complete
    ERROR = 4  # the worker cannot do the subtask (lock failure, missed deadline, stale ack)


class ReleaseReason(IntEnum):
    """Why a manager releases its robots (§4.1.3, §4.2.2.5)."""

    SUCCESS = 0
    ERROR = 1
    TIMEOUT = 2
    TAKEN = 3  # answer to a request for a task another manager already holds (our addition)


@dataclass(frozen=True)
class TaskRequestPacket:
    """Task request packet, TRP (Table 3). One per robot slot of each subtask (§4.2.2.2).

    ``source_id`` is the subtask's id, ``root_id`` the composite it belongs to (our addition, so
    two managers of one task can notice each other), ``task_position`` (m) where the subtask is
    (our addition: with nested tasks a subtask need not be at the manager). Times are on the
    manager's clock.
    """

    KIND: typing.ClassVar[PacketKind] = PacketKind.REQUEST
    packet_id: int
    own_id: int
    own_type: int
    requested_type: int
    requested_task_type: int
    source_id: int
    root_id: int
    request_time: float
    expiration_time: float
    own_fitness: float
    requested_fitness: float
    own_position: tuple[float, float, float]
    communication_range: float
    task_position: tuple[float, float, float]


@dataclass(frozen=True)
class TaskResponsePacket:
    """Task response packet, TRSP (Table 4). ``packet_id`` equals the answered TRP's id;
    ``own_fitness`` is the worker candidate's fitness relative to that TRP; ``response_time`` is
    on the worker's clock."""

    KIND: typing.ClassVar[PacketKind] = PacketKind.RESPONSE
    packet_id: int
    own_id: int
    manager_id: int
    own_type: int
    response_time: float
    own_fitness: float
    own_position: tuple[float, float, float]


@dataclass(frozen=True)
class TaskAcknowledgePacket:
    """Task acknowledge packet, TAP (Table 5). ``expiration_time`` (manager's clock) is when the
    worker must have reached the subtask. ``source_id`` and ``task_position`` (m) name the
    subtask it is given (our addition: a surplus responder may be given another subtask of the
    same type from the same manager; see docs/thesis-notes.md)."""

    KIND: typing.ClassVar[PacketKind] = PacketKind.ACKNOWLEDGE
    packet_id: int
    response_packet_id: int
    manager_id: int
    worker_id: int
    acknowledge_time: float
    expiration_time: float
    source_id: int
    task_position: tuple[float, float, float]


@dataclass(frozen=True)
class TaskInformPacket:
    """Arrival inform, TAIP (§4.2.2.5): the worker is at subtask ``source_id``. ``ready`` is
    whether the worker senses the subtask as ready (a sequential subtask's predecessor is done)."""

    KIND: typing.ClassVar[PacketKind] = PacketKind.INFORM
    packet_id: int
    worker_id: int
    manager_id: int
    source_id: int
    inform_time: float
    ready: bool


@dataclass(frozen=True)
class ExecuteCommandPacket:
    """Execute command from the manager (§4.2.2.5): start subtask ``source_id``."""

    KIND: typing.ClassVar[PacketKind] = PacketKind.EXECUTE
    packet_id: int
    manager_id: int
    worker_id: int
    source_id: int
    command_time: float


@dataclass(frozen=True)
class TaskReportPacket:
    """Periodic execution report of a worker (§4.2.2.5); ``status`` is a :class:`ReportStatus`."""

    KIND: typing.ClassVar[PacketKind] = PacketKind.REPORT
    packet_id: int
    worker_id: int
    manager_id: int
    source_id: int
    report_time: float
    status: int
    ready: bool


@dataclass(frozen=True)
class ReleaseCommandPacket:
    """Release command (§4.1.3, §4.2.2.5): the addressee goes back to the free state.
    ``reason`` is a :class:`ReleaseReason`."""

    KIND: typing.ClassVar[PacketKind] = PacketKind.RELEASE
    packet_id: int
    manager_id: int
    worker_id: int
    root_id: int
    release_time: float
    reason: int


Packet = (
    TaskRequestPacket
    | TaskResponsePacket
    | TaskAcknowledgePacket
    | TaskInformPacket
    | ExecuteCommandPacket
    | TaskReportPacket
    | ReleaseCommandPacket
)

_PACKETS: dict[int, type] = {
    cls.KIND: cls
    for cls in (
        TaskRequestPacket,
        TaskResponsePacket,
        TaskAcknowledgePacket,
        TaskInformPacket,
        ExecuteCommandPacket,
        TaskReportPacket,
        ReleaseCommandPacket,
    )
}


def _layout(cls: type) -> tuple[tuple[str, type, int], ...]:
    """(field name, scalar type, number of words) of a packet class, in field order."""
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        tp = hints[f.name]
        if typing.get_origin(tp) is tuple:
            out.append((f.name, float, len(typing.get_args(tp))))
        else:
            out.append((f.name, tp, 1))
    return tuple(out)


_LAYOUTS = {kind: _layout(cls) for kind, cls in _PACKETS.items()}


def encode_packet(packet: Packet) -> tuple[float, ...]:
    """The data words of a packet: its kind, then its fields in order (tuples flattened)."""
    words: list[float] = [float(packet.KIND)]
    for name, _tp, n in _LAYOUTS[packet.KIND]:
        value = getattr(packet, name)
        if n == 1:
            words.append(float(value))
        else:
            words.extend(float(v) for v in value)
    return tuple(words)


def decode_packet(words: tuple[float, ...]) -> Packet | None:
    """The packet carried by ``words``, or None if the words are not a known packet."""
    if not words:
        return None
    try:
        kind = int(words[0])
        layout = _LAYOUTS[kind]
    except (KeyError, ValueError, OverflowError):
        return None
    if len(words) != 1 + sum(n for _name, _tp, n in layout):
        return None
    values = {}
    i = 1
    for name, tp, n in layout:
        if n == 1:
            v = words[i]
            values[name] = bool(v) if tp is bool else int(v) if tp is int else float(v)
        else:
            values[name] = tuple(float(v) for v in words[i : i + n])
        i += n
    return _PACKETS[kind](**values)


def checksum(mode: int, message_id: int, robot_id: int, words: tuple[float, ...]) -> int:
    """CRC-32 over the header and data words as they go on the wire (Table 2's CS)."""
    header = struct.pack("<qqqq", int(mode), int(message_id), int(robot_id), len(words) + 2)
    return zlib.crc32(header + struct.pack(f"<{len(words)}d", *words))


@dataclass(frozen=True)
class Message:
    """One message on the medium (Table 2).

    ``mode`` explicit or broadcast; ``message_id`` identifies the message (unique per sender);
    ``robot_id`` the addressee (``BROADCAST`` for broadcast); ``words`` the data words;
    ``checksum`` the CS word. ``sender`` is the transmitting robot: the medium knows it from
    the radio that transmitted, so it is not counted as a wire word.
    """

    mode: AddressingMode
    message_id: int
    robot_id: int
    words: tuple[float, ...]
    checksum: int
    sender: int

    @property
    def word_count(self) -> int:
        """Words in the message including the word count and the checksum (Table 2)."""
        return len(self.words) + 2

    @property
    def size_bytes(self) -> int:
        """Bytes on the wire: header, word count, data words and checksum."""
        return WORD_BYTES * (_HEADER_WORDS + self.word_count)

    # A broadcast reaches hundreds of robots as one Message object: its checksum test and its
    # decoded packet are computed once and kept on it (a message never changes; corruption on
    # the medium makes a new one). At 1,000 robots this saves ~10 µs of decide per robot-tick.

    def valid(self) -> bool:
        """True when the checksum matches the content (a corrupted message fails)."""
        ok = self.__dict__.get("_valid")
        if ok is None:
            ok = self.checksum == checksum(self.mode, self.message_id, self.robot_id, self.words)
            object.__setattr__(self, "_valid", ok)
        return ok

    def packet(self) -> Packet | None:
        """The decoded packet (shared by every receiver: packets are frozen), or None when the
        checksum fails or the words are unknown."""
        try:
            return self.__dict__["_packet"]
        except KeyError:
            pkt = decode_packet(self.words) if self.valid() else None
            object.__setattr__(self, "_packet", pkt)
            return pkt


def make_message(packet: Packet, sender: int, message_id: int, to: int | None = None) -> Message:
    """Wrap ``packet`` in a message from ``sender``: explicit to robot ``to``, or broadcast."""
    mode = AddressingMode.BROADCAST if to is None else AddressingMode.EXPLICIT
    robot_id = BROADCAST if to is None else int(to)
    words = encode_packet(packet)
    return Message(
        mode,
        int(message_id),
        robot_id,
        words,
        checksum(mode, message_id, robot_id, words),
        int(sender),
    )
