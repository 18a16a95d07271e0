"""Arrays recorded row by row in fixed-size blocks, optionally spilled to disk, so that what a
run records (trajectory, run-log samples) costs memory that does not grow with its length.

A :class:`ChunkedArray` holds rows of one shape and dtype. Rows fill a block of about
``BLOCK_BYTES``; a full block goes to the spill file when one is set (an anonymous temporary
file in the output folder: it has no name, so nothing is left behind even by ``SIGKILL``), else
it stays in memory as one compact array. When the spill file cannot be written (a full disk)
the block stays in memory and the run goes on; ``spill_error`` keeps the first error.

A spilled record holds one block in memory (``memory_bytes``), and that block's pages become
resident only as rows fill it. Blocks are therefore small: a 5-robot run records 37 arrays (the
trajectory, every run-log column, one per fitness term and behavior), most of them 8 to 40
bytes per simulated second, so 1 MB blocks took up to days to fill and showed as RSS growing
linearly for that long (about 4.7 MB per simulated hour, towards 37 MB); 64 KiB blocks bound
it at 2.4 MB, most of it filled within half an hour and all within four simulated hours.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterator, Sequence
from pathlib import Path

import numpy as np
import numpy.typing as npt

BLOCK_BYTES = 1 << 16  # bytes per block (rows are never split between blocks; a row larger
# than a block is a block of its own)


class ChunkedArray:
    """A growing array of rows of ``row_shape`` and ``dtype`` (see the module docstring)."""

    def __init__(self, row_shape: Sequence[int] = (), dtype: npt.DTypeLike = float) -> None:
        self.row_shape = tuple(int(s) for s in row_shape)
        self.dtype = np.dtype(dtype)
        self._row_bytes = max(1, int(np.prod(self.row_shape, dtype=np.int64)) * self.dtype.itemsize)
        self._block_rows = max(1, BLOCK_BYTES // self._row_bytes)
        self._buf = np.empty((self._block_rows, *self.row_shape), self.dtype)
        self._fill = 0  # rows in _buf
        self._blocks: list[np.ndarray] = []  # full blocks kept in memory (after the spilled rows)
        self._spilled = 0  # rows in the spill file (always the first rows)
        self._file = None
        self.spill_error: OSError | None = None

    def spill_to(self, folder: Path | str) -> None:
        """Write full blocks to an anonymous temporary file in ``folder`` from now on."""
        if self._file is None:
            self._file = tempfile.TemporaryFile(dir=folder)

    @property
    def shape(self) -> tuple[int, ...]:
        return (len(self), *self.row_shape)

    @property
    def memory_bytes(self) -> int:
        """Bytes of rows held in memory: the block being filled and any full blocks not
        spilled (one block, whatever the length, while spilling works)."""
        return self._buf.nbytes + sum(b.nbytes for b in self._blocks)

    def __len__(self) -> int:
        return self._spilled + self._block_rows * len(self._blocks) + self._fill

    def append(self, row: npt.ArrayLike) -> None:
        """Add one row (of ``row_shape``)."""
        self._buf[self._fill] = row
        self._fill += 1
        if self._fill == self._block_rows:
            self._flush()

    def extend(self, rows: npt.ArrayLike) -> None:
        """Add rows (k, *row_shape)."""
        rows = np.asarray(rows, dtype=self.dtype).reshape(-1, *self.row_shape)
        while len(rows):
            take = min(len(rows), self._block_rows - self._fill)
            self._buf[self._fill : self._fill + take] = rows[:take]
            self._fill += take
            rows = rows[take:]
            if self._fill == self._block_rows:
                self._flush()

    def _flush(self) -> None:
        self._fill = 0
        if self._file is not None and not self._blocks and self.spill_error is None:
            try:
                self._file.write(memoryview(self._buf).cast("B"))
                self._file.flush()
            except OSError as err:  # e.g. a full disk: keep the block in memory instead
                self.spill_error = err
                self._file.seek(self._spilled * self._row_bytes)
                self._file.truncate()
            else:
                self._spilled += self._block_rows
                return  # the buffer is free again
        self._blocks.append(self._buf)
        self._buf = np.empty_like(self._buf)

    def read(self, start: int, stop: int) -> np.ndarray:
        """Rows ``start:stop`` as a new array."""
        start, stop = max(0, start), min(len(self), stop)
        out = np.empty((max(0, stop - start), *self.row_shape), self.dtype)
        k = 0
        if start < self._spilled:
            end = min(stop, self._spilled)
            raw = os.pread(
                self._file.fileno(), (end - start) * self._row_bytes, start * self._row_bytes
            )
            out[: end - start] = np.frombuffer(raw, self.dtype).reshape(-1, *self.row_shape)
            k, start = end - start, end
        base = self._spilled
        for block in [*self._blocks, self._buf[: self._fill]]:
            lo, hi = max(start, base), min(stop, base + len(block))
            if lo < hi:
                out[k : k + hi - lo] = block[lo - base : hi - base]
                k += hi - lo
            base += len(block)
        return out

    def blocks(self, rows: int | None = None) -> Iterator[np.ndarray]:
        """All rows, ``rows`` at a time (default: one block)."""
        step = rows or self._block_rows
        for start in range(0, len(self), step):
            yield self.read(start, start + step)

    def array(self) -> np.ndarray:
        """All rows as one array (len, *row_shape)."""
        return self.read(0, len(self))

    def __array__(self, dtype: npt.DTypeLike = None, copy: bool | None = None) -> np.ndarray:
        a = self.array()
        return a if dtype is None else a.astype(dtype, copy=False)

    def close(self) -> None:
        """Drop the spill file (its rows can no longer be read)."""
        if self._file is not None:
            self._file.close()


class RaggedLog:
    """Per-sample dicts of named values, one dict per robot (the planner's fitness terms,
    behavior activity), kept as one :class:`ChunkedArray` (n,) per name; as an array it is
    (T, n, F), names in first-seen order, NaN where a robot lacked a name."""

    def __init__(self, n: int) -> None:
        self.n = n
        self.names: dict[str, int] = {}
        self._cols: list[ChunkedArray] = []
        self._start: list[int] = []  # first sample of each name
        self._samples = 0
        self._spill: Path | None = None
        self.dtype = np.dtype(float)

    def spill_to(self, folder: Path | str) -> None:
        """Spill every name's column (present and future) to ``folder``."""
        self._spill = Path(folder)
        for col in self._cols:
            col.spill_to(folder)

    @property
    def shape(self) -> tuple[int, int, int]:
        return (self._samples, self.n, len(self.names))

    @property
    def memory_bytes(self) -> int:
        """Bytes held in memory by all names' columns (see :attr:`ChunkedArray.memory_bytes`)."""
        return sum(col.memory_bytes for col in self._cols)

    def append(self, per_robot: Sequence[dict[str, float]]) -> None:
        """One sample: a dict of name → value for each robot."""
        rows: dict[int, np.ndarray] = {}
        for i, d in enumerate(per_robot):
            for k, v in d.items():
                j = self.names.get(k)
                if j is None:
                    j = self.names[k] = len(self._cols)
                    col = ChunkedArray((self.n,), float)
                    if self._spill is not None:
                        col.spill_to(self._spill)
                    self._cols.append(col)
                    self._start.append(self._samples)
                row = rows.get(j)
                if row is None:
                    row = rows[j] = np.full(self.n, np.nan)
                row[i] = float(v)
        for j, col in enumerate(self._cols):
            row = rows.get(j)
            col.append(np.full(self.n, np.nan) if row is None else row)
        self._samples += 1

    def read(self, start: int, stop: int) -> np.ndarray:
        """Samples ``start:stop`` as a (k, n, F) array."""
        start, stop = max(0, start), min(self._samples, stop)
        out = np.full((max(0, stop - start), self.n, len(self._cols)), np.nan)
        for j, (col, first) in enumerate(zip(self._cols, self._start, strict=True)):
            lo = max(start, first)
            if lo < stop:
                out[lo - start :, :, j] = col.read(lo - first, stop - first)
        return out

    def blocks(self) -> Iterator[np.ndarray]:
        """All samples, a block of rows at a time."""
        step = max(1, BLOCK_BYTES // max(1, 8 * self.n * max(1, len(self._cols))))
        for start in range(0, self._samples, step):
            yield self.read(start, start + step)

    def array(self) -> np.ndarray:
        return self.read(0, self._samples)

    def __array__(self, dtype: npt.DTypeLike = None, copy: bool | None = None) -> np.ndarray:
        a = self.array()
        return a if dtype is None else a.astype(dtype, copy=False)

    def close(self) -> None:
        for col in self._cols:
            col.close()
