"""One writer per run directory, and nothing written outside it.

* :func:`hold` takes an exclusive lock on ``RUN/.lock`` (``fcntl.flock``) for the rest of the
  process: ``train``, ``collect``, ``train-model`` and ``train-policy`` hold it while they write;
  ``report`` reads without it, and ``eval`` takes it only to record a cycle's evaluation as the
  run's step (while another process holds it, eval records nothing). A second writer is refused
  with "RUN is in use by pid N". The kernel drops a flock when its holder dies (even by ``kill
  -9``), so a lock file left by a dead process is simply taken over; the pid written into it is
  only for the message.
* :func:`safe_name` turns a spec or robot name into one path component (a descriptor's
  ``name: "x/../../../victim"`` must not steer the default run path out of ``runs/``).
* :func:`refuse_symlinks` refuses a run directory with symbolic links inside it (a planted
  ``metrics.jsonl`` or ``cycles/002`` link would make ``--resume`` write wherever it points).
"""

from __future__ import annotations

import os
import re
from pathlib import Path

from stlctl.errors import UserError

LOCK_NAME = ".lock"
_HELD: dict[str, int] = {}  # resolved run path -> open lock fd (kept open: the lock lasts the process)


class RunInUseError(UserError):
    """Another process is writing to the run directory."""


class UnsafeRunDirError(UserError):
    """The run directory contains symbolic links, or its name would leave the runs folder."""


def _lock_path(run: Path) -> Path:
    return Path(run) / LOCK_NAME


def holder(run: Path) -> int | None:
    """The pid recorded in the lock file (the last writer; it may have exited), if any."""
    try:
        text = _lock_path(run).read_text().strip()
    except OSError:
        return None
    return int(text) if text.isdigit() else None


def hold(run: Path) -> None:
    """Lock ``run`` for this process (idempotent); RunInUseError if another process holds it."""
    import fcntl

    run = Path(run)
    key = str(run.resolve())
    if key in _HELD or not run.is_dir():  # no directory: whoever opens it says so
        return
    flags = os.O_RDWR | os.O_CREAT | getattr(os, "O_NOFOLLOW", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(_lock_path(run), flags, 0o644)
    except OSError as exc:
        raise RunInUseError(f"{run}: cannot create its lock file {LOCK_NAME}: {exc.strerror or exc}") from None
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        os.close(fd)
        pid = holder(run)
        who = f"pid {pid}" if pid else "another process"
        raise RunInUseError(f"{run} is in use by {who} (a train, collect, train-model, train-policy, or an eval "
                            "recording its step); wait for it to finish, or stop it, then run this again") from None
    os.ftruncate(fd, 0)
    os.write(fd, f"{os.getpid()}\n".encode())
    _HELD[key] = fd


def release(run: Path) -> None:
    """Give the lock back before the process ends (a long-lived Python session)."""
    fd = _HELD.pop(str(Path(run).resolve()), None)
    if fd is not None:
        os.close(fd)  # closing the descriptor drops the flock


def release_all() -> None:
    """Give back every lock this process holds (the CLI does at the end of each command, so an
    in-process command behaves like a process of its own)."""
    for fd in _HELD.values():
        os.close(fd)
    _HELD.clear()


_UNSAFE = re.compile(r"(?:[^A-Za-z0-9._+-]|\.{2,})+")


def safe_name(name: str, fallback: str = "unnamed") -> str:
    """``name`` as one harmless path component: separators and other odd characters become ``-``,
    and no component is ``.``/``..`` or starts with a dot."""
    out = re.sub("-{2,}", "-", _UNSAFE.sub("-", str(name))).strip("-.")
    return out[:80] or fallback


def refuse_symlinks(run: Path) -> None:
    """UnsafeRunDirError naming the first symbolic link inside ``run`` (the run itself may be one)."""
    run = Path(run)
    for root, dirs, files in os.walk(run, followlinks=False):
        for name in sorted(dirs + files):
            p = Path(root) / name
            if p.is_symlink():
                raise UnsafeRunDirError(f"{p} is a symbolic link (to {os.readlink(p)}); stlctl writes only real "
                                        f"files inside a run directory. Remove the link, or copy the run")
