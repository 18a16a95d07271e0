"""Where a Rerun recording streams live: a viewer this run starts (``--rerun-spawn``) or one
already running (``--rerun-connect [ADDR]``), reached over gRPC on the loopback interface.

Nothing here waits without a bound. A viewer we start listens on 127.0.0.1 only (``rerun
--bind 127.0.0.1``; Rerun's own default is every interface). Before the gRPC sink is attached,
:func:`wait_for_viewer` polls the viewer's port for at most ``timeout`` s; a viewer that is not
there by then is a warning (the caller records to its file only), never a hang, and the end of
the run flushes the stream with a bounded wait too (:data:`FLUSH_TIMEOUT`).
"""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

DEFAULT_HOST = "127.0.0.1"
DEFAULT_PORT = 9876  # Rerun's default gRPC port
SPAWN_TIMEOUT = 15.0  # s for a viewer we started to listen
CONNECT_TIMEOUT = 5.0  # s for a running viewer to answer
FLUSH_TIMEOUT = 5.0  # s for the last data to reach the viewer at the end of the run


@dataclass(frozen=True)
class ViewerAddress:
    """A Rerun viewer's gRPC endpoint (host name or IP, TCP port)."""

    host: str = DEFAULT_HOST
    port: int = DEFAULT_PORT

    @property
    def url(self) -> str:
        """The gRPC proxy URL Rerun's SDK connects to."""
        host = f"[{self.host}]" if ":" in self.host else self.host
        return f"rerun+http://{host}:{self.port}/proxy"


def parse_address(text: str) -> ViewerAddress:
    """``HOST``, ``HOST:PORT``, ``:PORT``, ``PORT`` or a ``rerun+http://HOST:PORT/proxy`` URL →
    ViewerAddress (host default 127.0.0.1, port default 9876); ValueError otherwise."""
    raw = text.strip()
    s = raw
    for scheme in ("rerun+http://", "rerun+https://", "rerun://", "http://"):
        if s.startswith(scheme):
            s = s[len(scheme) :].split("/", 1)[0]
            break
    if s.startswith("["):  # [IPv6]:port
        host, _, rest = s[1:].partition("]")
        port_text = rest[1:] if rest.startswith(":") else ""
    elif s.count(":") == 1:
        host, port_text = s.split(":")
    elif s.isdigit():
        host, port_text = "", s
    else:
        host, port_text = s, ""
    try:
        port = int(port_text) if port_text else DEFAULT_PORT
    except ValueError:
        port = -1
    if not 0 < port < 65536 or any(c.isspace() for c in host):
        raise ValueError(
            f"expected HOST[:PORT] or rerun+http://HOST:PORT/proxy (port 1-65535), got {raw!r}"
        )
    return ViewerAddress(host or DEFAULT_HOST, port)


def parse_stride(text: str) -> int:
    """A whole number of control ticks >= 1 (``--rerun-every``); ValueError otherwise."""
    try:
        value = int(text)
    except ValueError:
        value = 0
    if not 1 <= value <= 1_000_000:
        raise ValueError(f"expected a whole number of control ticks in [1, 1000000], got {text!r}")
    return value


def port_open(addr: ViewerAddress, timeout: float = 0.5) -> bool:
    """True when something accepts TCP connections at ``addr`` (within ``timeout`` s)."""
    try:
        with socket.create_connection((addr.host, addr.port), timeout=timeout):
            return True
    except OSError:
        return False


def wait_for_viewer(
    addr: ViewerAddress, timeout: float, alive: subprocess.Popen | None = None
) -> bool:
    """Poll ``addr`` until it accepts connections (True) or ``timeout`` s pass (False); stops
    early when the process ``alive`` (a viewer we started) has exited."""
    deadline = time.monotonic() + timeout
    while True:
        if port_open(addr, timeout=min(0.5, max(0.05, deadline - time.monotonic()))):
            return True
        if alive is not None and alive.poll() is not None:
            return False
        if time.monotonic() >= deadline:
            return False
        time.sleep(0.1)


def rerun_executable() -> str | None:
    """The ``rerun`` viewer binary: the one beside this Python (a virtual environment's), else
    the one on PATH."""
    here = Path(sys.executable).parent / ("rerun.exe" if sys.platform == "win32" else "rerun")
    return str(here) if here.exists() else shutil.which("rerun")


def spawn_command(executable: str, port: int) -> list[str]:
    """The command line of a viewer listening on 127.0.0.1:``port`` only."""
    return [
        executable,
        "--bind",
        DEFAULT_HOST,
        "--port",
        str(port),
        "--expect-data-soon",
        "--memory-limit",
        "75%",
    ]


def spawn_viewer(port: int = DEFAULT_PORT) -> tuple[subprocess.Popen | None, str | None]:
    """Start a Rerun viewer on 127.0.0.1:``port`` in its own session (it outlives the run).
    Returns (process, None), or (None, why not)."""
    exe = rerun_executable()
    if exe is None:
        return None, "no rerun binary found (pip install rerun-sdk)"
    try:
        proc = subprocess.Popen(
            spawn_command(exe, port),
            stdin=subprocess.DEVNULL,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.DEVNULL,
            start_new_session=True,
        )
    except OSError as err:
        return None, f"could not start {exe}: {err.strerror or err}"
    return proc, None


def reach_viewer(
    spawn: bool, connect: ViewerAddress | None, port: int = DEFAULT_PORT
) -> tuple[ViewerAddress | None, str | None]:
    """The address to stream to, or (None, a warning saying why not and what happened).

    ``connect``: a running viewer, waited for at most CONNECT_TIMEOUT s. ``spawn``: reuse a
    viewer already listening on 127.0.0.1:``port``, else start one and wait at most SPAWN_TIMEOUT s
    for it to listen (a viewer that exits first, e.g. for want of a GPU, ends the wait)."""
    if connect is not None:
        if wait_for_viewer(connect, CONNECT_TIMEOUT):
            return connect, None
        return None, (
            f"no Rerun viewer answered at {connect.host}:{connect.port} within "
            f"{CONNECT_TIMEOUT:g} s (start one with `rerun`)"
        )
    if not spawn:
        return None, None
    addr = ViewerAddress(DEFAULT_HOST, port)
    if port_open(addr):
        return addr, None
    proc, why = spawn_viewer(addr.port)
    if proc is None:
        return None, f"could not start a Rerun viewer: {why}"
    if wait_for_viewer(addr, SPAWN_TIMEOUT, alive=proc):
        return addr, None
    if proc.poll() is None:
        proc.terminate()
        return None, f"the Rerun viewer started did not listen within {SPAWN_TIMEOUT:g} s"
    return None, (
        f"the Rerun viewer started exited (status {proc.returncode}) before listening; "
        "run `rerun` by hand to see why"
    )
