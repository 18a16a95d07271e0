"""Text logs of a Rerun recording: the allocation packets of §4.2.2 (Tables 3-5 and the
execution-phase packets of §4.2.2.5) and the task events of §4.1.

Each packet is written with every field of its table, once to ``events/auction`` (what was
sent, the whole swarm's log) and per robot to ``robots/<id>/auction/sent`` and, for every
robot it reached, ``robots/<receiver>/auction/received`` (after the communication medium's
range, loss and checksum, §5.4: what that robot's auction actually saw).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence

import rerun as rr

from mjswarm.messages import Message, PacketKind, ReleaseReason, ReportStatus
from mjswarm.record.rerun_columns import Columns

_LABELS = {
    PacketKind.REQUEST: "TRP",
    PacketKind.RESPONSE: "response",
    PacketKind.ACKNOWLEDGE: "acknowledge",
    PacketKind.INFORM: "arrival",
    PacketKind.EXECUTE: "execute",
}


def _fmt(v: object) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, tuple):
        return "(" + ", ".join(_fmt(x) for x in v) + ")"
    return str(v)


def packet_label(packet) -> tuple[str, str]:
    """(name, log level) of an allocation packet: TRP, response, acknowledge, arrival,
    execute, report / failure, release (reason) / failure (error)."""
    kind = packet.KIND
    if kind in _LABELS:
        return _LABELS[kind], "INFO"
    if kind == PacketKind.REPORT:
        return ("failure", "ERROR") if packet.status == ReportStatus.ERROR else ("report", "DEBUG")
    reason = ReleaseReason(packet.reason)  # RELEASE
    label, level = {
        ReleaseReason.ERROR: ("failure", "ERROR"),
        ReleaseReason.TIMEOUT: ("release", "WARN"),
    }.get(reason, ("release", "INFO"))
    return f"{label} ({reason.name.lower()})", level


def packet_fields(packet) -> str:
    """``[TypeName] field=value ...``: every field of the packet's table."""
    fields = " ".join(
        f"{f.name}={_fmt(getattr(packet, f.name))}" for f in dataclasses.fields(packet)
    )
    return f"[{type(packet).__name__}] {fields}"


def _to(msg: Message) -> str:
    return "all" if msg.robot_id < 0 else f"robot {msg.robot_id}"


def describe_message(msg: Message) -> tuple[str, str] | None:
    """(text, level) of one allocation message for the swarm's auction log, None when it
    carries no packet (not an allocation message, or a corrupted one)."""
    packet = msg.packet()
    if packet is None:
        return None
    label, level = packet_label(packet)
    label = "TRP sent" if label == "TRP" else label
    return f"{label}: robot {msg.sender} → {_to(msg)} {packet_fields(packet)}", level


def add_auction(
    cols: Columns, tick: int, outboxes: Sequence[Sequence], inboxes: Sequence[Sequence]
) -> None:
    """Rows of this tick's packets: sent (``outboxes[i]`` of robot i) and received
    (``inboxes[i]``, the deliveries robot i reads next tick)."""
    for i, outbox in enumerate(outboxes):
        for msg in outbox:
            packet = msg.packet() if isinstance(msg, Message) else None
            if packet is None:
                continue
            label, level = packet_label(packet)
            fields = packet_fields(packet)
            swarm = "TRP sent" if label == "TRP" else label
            text = f"{swarm}: robot {msg.sender} → {_to(msg)} {fields}"
            cols.add("events/auction", rr.TextLog, tick, text=text, level=level)
            text = f"sent {label} → {_to(msg)} {fields}"
            cols.add(f"robots/{i}/auction/sent", rr.TextLog, tick, text=text, level=level)
    for i, inbox in enumerate(inboxes):
        for msg in inbox:
            packet = msg.packet() if isinstance(msg, Message) else None
            if packet is None:
                continue
            label, level = packet_label(packet)
            text = f"received {label} from robot {msg.sender} {packet_fields(packet)}"
            cols.add(f"robots/{i}/auction/received", rr.TextLog, tick, text=text, level=level)


def add_task_events(cols: Columns, tick: int, events: Sequence) -> None:
    """Rows of this tick's task events (§4.1): spawn, progress, complete, restart, timeout."""
    for e in events:
        robots = ", ".join(str(r) for r in e.robots)
        text = (
            f"{e.kind}: task {e.task_id} (root {e.root_id}) robots [{robots}] "
            f"progress {e.progress:.1f} s"
        )
        level = "WARN" if e.kind in ("restart", "timeout") else "INFO"
        cols.add("events/tasks", rr.TextLog, tick, text=text, level=level)
