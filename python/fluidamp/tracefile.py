"""The trace file of a run, written in chunks as the run records them, and
the bounded copy of the trace the figure is drawn from.

* :class:`TraceWriter` appends chunks (dicts of equal-length arrays) to
  ``trace.csv`` (``%.9g``, the text ``DataFrame.to_csv`` gives the whole
  trace) or ``trace.parquet`` (one row group per chunk, float64 columns),
  after ``sim.trace_format``.
* :class:`FigureTrace` keeps every row of a run of up to
  :data:`FIGURE_ROWS` rows, and of a longer one the minimum and the maximum
  of every column over each of :data:`FIGURE_BUCKETS` buckets of rows (the
  envelope a line plot of the whole trace shows).
* :func:`read_trace` reads a trace file back whole.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from fluidamp.errors import UserError

#: Rows per chunk a streamed run hands over (1.8 MB of a one-axis trace's
#: 28 columns; a Parquet row group each).
CHUNK_ROWS = 1 << 13

#: Rows formatted as CSV at a time, between which a stop request is honoured
#: (formatting is slow: ~0.1 s for these on a busy machine).
CSV_BLOCK_ROWS = 1 << 10

#: Runs of up to this many rows are drawn from every row (the shipped
#: scenarios record up to 20 001).
FIGURE_ROWS = 25_000

#: Buckets a longer run is drawn from (two rows each: four per pixel of the
#: figure's width; a zigzag of many more costs the renderer ~100 MB).
FIGURE_BUCKETS = 4_000

#: Rows of a Parquet row group. The writer keeps ~23 kB of metadata per
#: row group until the file is closed (pyarrow), so few large ones: 0.36 B
#: a row, against a buffer of 14.7 MB of a one-axis trace.
PARQUET_ROW_GROUP = 1 << 16

FORMATS = {"csv": "trace.csv", "parquet": "trace.parquet"}


def file_name(fmt: str) -> str:
    """``trace.csv`` or ``trace.parquet`` for ``sim.trace_format``."""
    return FORMATS[fmt]


def _pyarrow():
    try:
        import pyarrow as pa
        import pyarrow.parquet as pq
    except ImportError:
        raise UserError('sim.trace_format = "parquet" needs pyarrow (pip install pyarrow, or fluidamp[sweep]); "csv" does not') from None
    return pa, pq


class TraceWriter:
    """Appends chunks of a trace to ``path`` in format ``fmt`` ("csv" or "parquet")."""

    def __init__(self, path: str | Path, fmt: str, stopped=None):
        """``stopped()``: whether to give up (raises KeyboardInterrupt between CSV blocks)."""
        if fmt not in FORMATS:
            raise UserError(f"sim.trace_format {fmt!r}: use one of {', '.join(map(repr, FORMATS))}")
        self.path, self.fmt, self.stopped = Path(path), fmt, stopped
        self.rows = 0
        self._file = None
        self._parquet = None
        self._pending: list = []
        self._pending_rows = 0

    def write(self, cols: dict) -> None:
        """Appends the rows of ``cols`` (column name -> array, trace order)."""
        if self.fmt == "csv":
            df = pd.DataFrame(cols)
            if self._file is None:
                self._file = open(self.path, "w", newline="")
                df.iloc[:0].to_csv(self._file, index=False)
            for i in range(0, len(df), CSV_BLOCK_ROWS):
                if self.stopped is not None and self.stopped():
                    raise KeyboardInterrupt
                df.iloc[i:i + CSV_BLOCK_ROWS].to_csv(self._file, header=False, index=False, float_format="%.9g")
        else:
            pa, pq = _pyarrow()
            table = pa.table({k: np.asarray(v, dtype=np.float64) for k, v in cols.items()})
            if self._parquet is None:
                # Plain float64 pages, byte-split and zstd-compressed: never
                # more than 8 B a value (a dictionary can be more), ~5 B here.
                self._parquet = pq.ParquetWriter(self.path, table.schema, use_dictionary=False, compression="zstd", use_byte_stream_split=True)
            self._pending.append(table)
            self._pending_rows += table.num_rows
            if self._pending_rows >= PARQUET_ROW_GROUP:
                self._flush()
        self.rows += len(next(iter(cols.values()), ()))

    def _flush(self) -> None:
        """Writes the buffered chunks as one row group."""
        if self._pending:
            pa, _ = _pyarrow()
            self._parquet.write_table(pa.concat_tables(self._pending), row_group_size=self._pending_rows)
            self._pending, self._pending_rows = [], 0

    def close(self) -> None:
        """Finishes the file (a Parquet file's footer)."""
        if self._file is not None:
            self._file.close()
            self._file = None
        if self._parquet is not None:
            self._flush()
            self._parquet.close()
            self._parquet = None

    def __enter__(self) -> "TraceWriter":
        return self

    def __exit__(self, *exc) -> bool:
        self.close()
        return False


def read_trace(path: str | Path) -> pd.DataFrame:
    """A trace file read back whole."""
    path = Path(path)
    if path.suffix == ".parquet":
        _pyarrow()
        return pd.read_parquet(path)
    return pd.read_csv(path)


class FigureTrace:
    """The rows the figure is drawn from, for a run expected to record ``rows`` rows.

    Up to :data:`FIGURE_ROWS` rows every row is kept (the figure of the whole
    trace). Beyond, each of about :data:`FIGURE_BUCKETS` buckets of
    consecutive rows becomes two: time of
    the bucket's first and last row, every other column's minimum and
    maximum over the bucket, so peaks and oscillation envelopes stay visible.
    """

    def __init__(self, rows: int):
        self.bucket = -(-int(rows) // FIGURE_BUCKETS) if rows > FIGURE_ROWS else 1
        self._parts: list[dict] = []
        self._carry: dict | None = None

    def add(self, cols: dict) -> None:
        cols = {k: np.asarray(v) for k, v in cols.items()}
        if self.bucket == 1:
            self._parts.append(cols)
            return
        if self._carry is not None:
            cols = {k: np.concatenate([self._carry[k], v]) for k, v in cols.items()}
        n = len(cols["t"])
        full = n // self.bucket * self.bucket
        if full:
            self._parts.append(self._reduce({k: v[:full] for k, v in cols.items()}, self.bucket))
        self._carry = {k: v[full:].copy() for k, v in cols.items()}

    @staticmethod
    def _reduce(cols: dict, b: int) -> dict:
        out = {}
        for k, v in cols.items():
            m = v.reshape(-1, b)
            pair = np.empty((m.shape[0], 2))
            if k == "t":
                pair[:, 0], pair[:, 1] = m[:, 0], m[:, -1]
            else:
                pair[:, 0], pair[:, 1] = m.min(axis=1), m.max(axis=1)
            out[k] = pair.ravel()
        return out

    def frame(self) -> pd.DataFrame:
        parts = list(self._parts)
        if self._carry is not None and len(self._carry["t"]):
            parts.append(self._reduce(self._carry, len(self._carry["t"])))
        if not parts:
            return pd.DataFrame()
        return pd.DataFrame({k: np.concatenate([p[k] for p in parts]) for k in parts[0]})
