"""Writing run outputs safely: never leave a half-written file behind.

Every output goes through :func:`atomic_file`: a new temporary file with a unique name in the
destination's folder (created with ``O_EXCL | O_NOFOLLOW``, so a symlink planted at the
destination or at a temporary name is never followed), written, flushed and ``fsync``-ed, then
renamed over the destination with ``os.replace`` (which replaces a symlink there, not its
target). A failed write (a full disk) removes the temporary file, leaves whatever was at the
destination untouched and raises ``OSError`` with ``filename`` set to the destination.

:func:`write_npz` streams arrays into an ``.npz`` (the zip of ``.npy`` members that
``numpy.load`` reads) block by block, so arrays recorded in chunks (:mod:`mjswarm.chunks`)
are never assembled in memory.
"""

from __future__ import annotations

import contextlib
import json
import os
import tempfile
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import IO, Any, Protocol

import numpy as np


class BlockArray(Protocol):
    """An array known by its dtype and shape whose C-order data comes as row blocks."""

    dtype: np.dtype
    shape: tuple[int, ...]

    def blocks(self) -> Iterator[np.ndarray]: ...


@contextlib.contextmanager
def atomic_file(path: Path | str, mode: str = "wb") -> Iterator[IO]:
    """Open a temporary file beside ``path`` for writing; on a clean exit make it ``path``
    (fsync + ``os.replace``, mode 0644), on any error remove it and leave ``path`` as it was.
    An ``OSError`` while writing is re-raised naming ``path``."""
    path = Path(path)
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as err:
        raise OSError(err.errno, err.strerror, str(path)) from err
    try:
        with os.fdopen(fd, mode, **({} if "b" in mode else {"newline": ""})) as f:
            yield f
            f.flush()
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, path)
    except BaseException as err:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        if isinstance(err, OSError) and err.filename is None and err.errno is not None:
            raise OSError(err.errno, err.strerror, str(path)) from err
        raise
    _sync_folder(path.parent)


def _sync_folder(folder: Path) -> None:
    """fsync a folder so that a rename in it survives a crash (best effort)."""
    try:
        fd = os.open(folder, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


def write_json_atomic(path: Path, obj: Any) -> None:
    """Write JSON (indented, newline-terminated) to ``path`` atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    text = json.dumps(obj, indent=2) + "\n"  # serialise first: a bad value leaves no temp file
    with atomic_file(path, "w") as f:
        f.write(text)


def write_text_atomic(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` atomically."""
    with atomic_file(path, "w") as f:
        f.write(text)


def write_npz(path: Path, arrays: Mapping[str, np.ndarray | BlockArray]) -> None:
    """Write a compressed ``.npz`` of ``arrays`` (numpy arrays or :class:`BlockArray`\\ s,
    streamed block by block) to ``path`` atomically; ``numpy.load`` reads it as usual."""
    with (
        atomic_file(path, "wb") as f,
        zipfile.ZipFile(f, "w", compression=zipfile.ZIP_DEFLATED, allowZip64=True) as zf,
    ):
        for name, value in arrays.items():
            with zf.open(f"{name}.npy", "w", force_zip64=True) as member:
                if isinstance(value, np.ndarray):
                    np.lib.format.write_array(member, value, allow_pickle=False)
                    continue
                header = {
                    "descr": np.lib.format.dtype_to_descr(np.dtype(value.dtype)),
                    "fortran_order": False,
                    "shape": tuple(value.shape),
                }
                np.lib.format.write_array_header_1_0(member, header)
                for block in value.blocks():
                    member.write(np.ascontiguousarray(block, dtype=value.dtype).tobytes())
