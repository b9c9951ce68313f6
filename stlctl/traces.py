"""Recorded traces (CSV) -> signal tensors for the robustness monitor.

A CSV has a header row and one row per time step. Column names are either

* the robot's state names (with ``--robot``): signals are computed by the robot's maps, or
* signal names: ``x`` is a scalar signal; ``p.x, p.y, p.z`` or ``p[0], p[1], p[2]`` form the
  vector signal ``p``.

A column named ``t`` or ``time`` is not a signal; when no dt is known it gives one (the median
step, which must be uniform).
"""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from stlctl.robots.descriptor import RobotSpec

TIME_COLUMNS = ("t", "time")
_COMPONENT = re.compile(r"^([A-Za-z_][A-Za-z0-9_]*)(?:\.([xyz])|\[(\d+)\])$")


class TraceError(ValueError):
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

    def time_step(self) -> float | None:
        for name in TIME_COLUMNS:
            if name in self.columns and self.length >= 2:
                d = np.diff(self.column(name))
                step = float(np.median(d))
                if step <= 0 or np.abs(d - step).max() > 1e-6 * max(1.0, step):
                    raise TraceError(f"{self.path}: column {name!r} is not evenly spaced; cannot infer dt")
                return step
        return None


def read_trace(path: Path) -> Trace:
    try:
        with open(path, newline="") as fh:
            rows = list(csv.reader(fh))
    except FileNotFoundError:
        raise TraceError(f"{path}: no such file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise TraceError(f"{path}: cannot read ({exc})") from None
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if not rows:
        raise TraceError(f"{path}: empty file (expected a header row and one row per time step)")
    header = [c.strip() for c in rows[0]]
    if len(set(header)) != len(header):
        raise TraceError(f"{path}:1: duplicate column names in the header")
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
    for col in trace.columns:
        if col in TIME_COLUMNS:
            continue
        m = _COMPONENT.match(col)
        if m:
            idx = "xyz".index(m.group(2)) if m.group(2) else int(m.group(3))
            dims[m.group(1)] = max(dims.get(m.group(1), 0), idx + 1)
        else:
            dims[col] = 1
    return dims


def signals_from_columns(trace: Trace, dims: dict[str, int], dtype: torch.dtype) -> dict[str, torch.Tensor]:
    out: dict[str, torch.Tensor] = {}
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
        out[name] = torch.as_tensor(np.stack(cols, axis=-1), dtype=dtype)[None]
    return out


def trace_signals(trace: Trace, robot: RobotSpec | None, needed: set[str],
                  dtype: torch.dtype = torch.float64) -> dict[str, torch.Tensor]:
    """Signals ``name -> (1, T+1, d)`` for the names a formula needs."""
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
