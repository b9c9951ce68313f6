"""Atomic file writes: a temporary file in the same folder, fsync, then rename into place, so a
kill at any moment leaves the old file or the new one, never half of one."""

from __future__ import annotations

import io
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any

from stlctl.errors import UserError


def _file_mode() -> int:
    """What ``open()`` would give a new file: 0o666 less the umask (mkstemp's own 0o600 would make
    a shared run unreadable to colleagues)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def atomic_write_bytes(path: Path, data: bytes) -> None:
    path = Path(path)
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, NotADirectoryError):  # a file where a folder should be (e.g. RUN/plots replaced)
        raise UserError(f"cannot write {path}: {path.parent} or a folder above it is a file, not a folder") from None
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    except OSError as exc:  # name the file being written, not its temporary name (same errno, same subclass)
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    try:
        os.fchmod(fd, _file_mode())
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def atomic_write_text(path: Path, text: str) -> None:
    atomic_write_bytes(path, text.encode())


def atomic_save_torch(path: Path, obj: Any) -> None:
    import torch

    buf = io.BytesIO()
    torch.save(obj, buf)
    atomic_write_bytes(path, buf.getvalue())


def json_plain(x: Any) -> Any:
    """``x`` for strict JSON: non-finite floats as None; numpy arrays and scalars (anything with
    ``tolist``), tuples and paths as JSON types; recursively."""
    if isinstance(x, dict):
        return {str(k): json_plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [json_plain(v) for v in x]
    if isinstance(x, bool | int | str) or x is None:
        return x
    if isinstance(x, float):
        return x if math.isfinite(x) else None
    if isinstance(x, Path):
        return str(x)
    if hasattr(x, "tolist"):  # numpy arrays and scalars, without importing numpy here
        return json_plain(x.tolist())
    return x


def strict_json(obj: Any, indent: int | None = None) -> str:
    """JSON text that every parser accepts: a non-finite number is ``null`` (never ``NaN``/``Infinity``)."""
    return json.dumps(json_plain(obj), indent=indent, allow_nan=False)
