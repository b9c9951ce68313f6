"""Recorded traces (CSV) -> signal tensors for the robustness monitor.

A CSV has a header row and one row per time step. Column names are either

* the robot's state names (with ``--robot``): signals are computed by the robot's maps, or
* signal names: ``x`` is a scalar signal; ``p.x, p.y, p.z`` or ``p[0], p[1], p[2]`` form the
  vector signal ``p``.

A column named ``t`` or ``time`` is not a signal; when no dt is known it gives one (the median
step, which must be uniform where the spec has seconds to convert: log time stamps with jitter
are fine for a spec in steps).

Every problem with a CSV is a :class:`TraceError` naming the file (and line or column): the file
is read as bytes and decoded as UTF-8 (a byte-order mark, as Excel writes it, is dropped), a
header without rows is refused, and a vector component that the spec reads but the CSV lacks
(``p.y``) is reported against the CSV, not the spec.
"""

from __future__ import annotations

import csv
import io
import re
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from stlctl.errors import UserError

if TYPE_CHECKING:  # torch and the robots only where a trace becomes tensors (fast start: monitor)
    import torch

    from stlctl.robots.descriptor import RobotSpec
    from stlctl.spec import Spec

TIME_COLUMNS = ("t", "time")
_COMPONENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\.([xyz])|\[(\d+)\])$")
# A component read in spec text: `p.y`, `p [1]` (comments are removed first).
_READ = re.compile(r"(?<![A-Za-z0-9_.])([A-Za-z_][A-Za-z0-9_]*)\s*(?:\.\s*([xyz])(?![A-Za-z0-9_])|\[\s*(\d+)\s*\])")


class TraceError(UserError, ValueError):
    """A trace file cannot be used; the message names the file (and line or column)."""


@dataclass
class Trace:
    path: Path
    columns: list[str]
    data: np.ndarray  # (T+1, ncols)

    @property
    def length(self) -> int:
        return self.data.shape[0]

    def column(self, name: str) -> np.ndarray:
        return self.data[:, self.columns.index(name)]

    def time_step(self, strict: bool = True) -> float | None:
        """dt from the time column; an uneven column raises, or with ``strict=False`` gives None: a
        spec in steps needs no dt, and :func:`spec_for_trace` raises this only when the spec does."""
        for name in TIME_COLUMNS:
            if name in self.columns and self.length >= 2:
                d = np.diff(self.column(name))
                step = float(np.median(d))
                if step <= 0 or np.abs(d - step).max() > 1e-6 * max(1.0, step):
                    if not strict:
                        return None
                    what = "does not increase" if step <= 0 else "is not evenly spaced"
                    raise TraceError(f"{self.path}: column {name!r} {what} (steps from {d.min():g} to "
                                     f"{d.max():g}), so it gives no dt for the spec's seconds; pass --dt SECONDS")
                return step
        return None


def _read_text(path: Path) -> str:
    try:
        if Path(path).is_dir():
            raise TraceError(f"{path}: is a directory, not a CSV file")
        data = Path(path).read_bytes()
    except FileNotFoundError:
        raise TraceError(f"{path}: no such file") from None
    except OSError as exc:
        raise TraceError(f"{path}: cannot read ({exc.strerror or exc})") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        off = exc.start + len(data) - len(exc.object)  # exc.start counts from after a byte-order mark
        line = data.count(b"\n", 0, off) + 1
        raise TraceError(f"{path}:{line}: not UTF-8 text (invalid byte 0x{data[off]:02x} at byte offset "
                         f"{off}); save the CSV as UTF-8") from None


def read_trace(path: Path) -> Trace:
    """Read a CSV trace: a header row, then one row of numbers per time step."""
    text = _read_text(path)
    if "\x00" in text:
        raise TraceError(f"{path}: contains NUL bytes; this is not a CSV text file")
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as exc:
        raise TraceError(f"{path}: not a readable CSV file ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise TraceError(f"{path}: empty file (expected a header row and one row per time step)")
    header = [c.strip() for c in rows[0]]
    if len(set(header)) != len(header):
        dup = next(c for c in header if header.count(c) > 1)
        raise TraceError(f"{path}:1: duplicate column name {dup!r} in the header")
    if any(not c for c in header):
        raise TraceError(f"{path}:1: column {header.index('') + 1} of the header has no name")
    if len(rows) == 1:
        raise TraceError(f"{path}: only a header row, no samples (expected one row per time step)")
    data = np.empty((len(rows) - 1, len(header)))
    for i, row in enumerate(rows[1:], start=2):
        if len(row) != len(header):
            raise TraceError(f"{path}:{i}: {len(row)} values but the header has {len(header)} columns")
        for j, cell in enumerate(row):
            try:
                data[i - 2, j] = float(cell)
            except ValueError:
                raise TraceError(f"{path}:{i}: column {header[j]!r}: {cell.strip()!r} is not a number") from None
    if not np.isfinite(data).all():
        i, j = np.argwhere(~np.isfinite(data))[0]
        raise TraceError(f"{path}:{i + 2}: column {header[j]!r} is not finite")
    return Trace(Path(path), header, data)


def signal_dims_of(trace: Trace) -> dict[str, int]:
    """Signals named by the header: scalars and ``name.x`` / ``name[i]`` vectors."""
    dims: dict[str, int] = {}
    seen: dict[tuple[str, int], str] = {}  # (signal, component) -> its column; -1: a scalar column
    for col in trace.columns:
        if col in TIME_COLUMNS:
            continue
        m = _COMPONENT.match(col)
        if m:
            name, idx = m.group(1), "xyz".index(m.group(2)) if m.group(2) else int(m.group(3))
            other = seen.get((name, idx)) or seen.get((name, -1))
        else:
            name, idx = col, -1
            other = next((c for (n, _), c in seen.items() if n == name), None)
        if other is not None:  # p and p.x, or p.x and p[0]: which one is meant?
            raise TraceError(f"{trace.path}:1: columns {other!r} and {col!r} both give signal {name!r}; keep one")
        seen[(name, idx)] = col
        dims[name] = max(dims.get(name, 0), idx + 1) if m else 1
    return dims


def signals_from_columns(trace: Trace, dims: dict[str, int], dtype: torch.dtype) -> dict[str, torch.Tensor]:
    import torch

    return {name: torch.as_tensor(v, dtype=dtype)[None] for name, v in signal_arrays(trace, dims).items()}


def signal_arrays(trace: Trace, dims: dict[str, int]) -> dict[str, np.ndarray]:
    """Signals ``name -> (T+1, d)`` numpy arrays from the header's columns (no torch)."""
    out: dict[str, np.ndarray] = {}
    for name, d in dims.items():
        if d == 1 and name in trace.columns:
            cols = [trace.column(name)]
        else:
            cols = []
            for i in range(d):
                cands = [f"{name}[{i}]"] + ([f"{name}.{'xyz'[i]}"] if i < 3 else [])
                hit = [c for c in cands if c in trace.columns]
                if not hit:
                    raise TraceError(f"{trace.path}: signal {name!r} has no column for component {i} "
                                     f"(expected {' or '.join(cands)})")
                cols.append(trace.column(hit[0]))
        out[name] = np.stack(cols, axis=-1)
    return out


def trace_signals(trace: Trace, robot: RobotSpec | None, needed: set[str],
                  dtype: torch.dtype | None = None) -> dict[str, torch.Tensor]:
    """Signals ``name -> (1, T+1, d)`` (float64 unless ``dtype``) for the names a formula needs."""
    import torch

    dtype = torch.float64 if dtype is None else dtype
    if robot is not None and all(s in trace.columns for s in robot.state_names):
        states = torch.as_tensor(
            np.stack([trace.column(s) for s in robot.state_names], axis=-1), dtype=dtype)[None]
        return {name: robot.signals[name].fn(states) for name in needed}
    dims = signal_dims_of(trace)
    if robot is not None:
        missing = [s for s in robot.state_names if s not in trace.columns]
        if not all(name in dims for name in needed):
            raise TraceError(f"{trace.path}: needs the robot's state columns (missing: {', '.join(missing[:5])}) "
                             f"or signal columns for {', '.join(sorted(needed))}")
        dims = {n: robot.signals[n].dim for n in needed}
    absent = sorted(needed - set(dims))
    if absent:
        raise TraceError(f"{trace.path}: no column for signal {absent[0]!r} (columns: {', '.join(trace.columns)})")
    return signals_from_columns(trace, {n: dims[n] for n in needed}, dtype)


def spec_for_trace(spec_path: Path, trace: Trace, dt: float | None) -> Spec:
    """The spec read against a CSV's own signals (no robot): the header declares names and sizes.

    ``dt``: from --dt or ``trace.time_step(strict=False)``; None where the time column is uneven,
    which is an error only for a spec that has seconds to convert."""
    from stlctl.spec import parse_spec, read_spec_text
    from stlctl.spec.errors import NeedsDtError, UnknownNameError

    text = read_spec_text(spec_path)
    dims = signal_dims_of(trace)
    missing_component(trace, text, dims, spec_path)
    try:
        return parse_spec(text, str(spec_path), dims, dt, for_filter=False,
                          signal_origin=f"the signals of {trace.path} (its columns)")
    except NeedsDtError:
        if dt is None:
            trace.time_step()  # an uneven time column is why there is no dt: say that instead
        raise
    except UnknownNameError as exc:
        name = next((c for c in TIME_COLUMNS if c in trace.columns and exc.message == f"unknown name {c!r}"), None)
        if name is not None:  # the CSV has it, as its time column
            exc.hint = f"{trace.path} has a column {name!r}, but 't' and 'time' are its time stamps, never a signal"
        raise


def missing_component(trace: Trace, spec_text: str, dims: dict[str, int], spec_path: Path) -> None:
    """Raise a TraceError if the spec reads ``p.y`` / ``p[i]`` of a CSV vector that has no such column."""
    from stlctl.spec.errors import normalize_newlines

    vectors = {m.group(1) for c in trace.columns if (m := _COMPONENT.match(c))}
    lines = normalize_newlines(spec_text).split("\n")  # the parser's lines, for the same line:col
    for n, line in enumerate(lines, 1):
        code = line.split("#", 1)[0]
        for m in _READ.finditer(code):
            name = m.group(1)
            if name not in vectors:
                continue
            i = "xyz".index(m.group(2)) if m.group(2) else int(m.group(3))
            cands = [f"{name}[{i}]"] + ([f"{name}.{'xyz'[i]}"] if i < 3 else [])
            if not any(c in trace.columns for c in cands):
                raise TraceError(f"{trace.path}: no column {' or '.join(cands)}, which {spec_path}:{n}:"
                                 f"{m.start() + 1} reads (columns: {', '.join(trace.columns)})")
            if dims.get(name) == 1:  # a lone p.x column makes p a scalar, which has no component .x
                col = next(c for c in cands if c in trace.columns)
                raise TraceError(f"{trace.path}: {col} is the only column of {name!r}, so {name} is a scalar "
                                 f"without components ({spec_path}:{n}:{m.start() + 1} reads one); add the "
                                 f"columns of {name}'s other components, or name the column {name!r} and "
                                 f"read it as {name}")
