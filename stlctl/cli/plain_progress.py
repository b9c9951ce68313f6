"""Progress as plain lines, for output that is not a terminal (cluster logs, ``nohup``, CI).

A line when a phase starts and when it ends, and in between at most one every ``every`` seconds
(10 by default), with the count, the elapsed time and the step's latest status (the model's loss,
the policy's objective)::

    [  0:12] cycle 1: model (96 transitions): 40/200 (loss 0.0213, held-out 0.0301)
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import TextIO


class PlainProgress:
    """The loop's ``Progress`` protocol as lines on ``stream``. A phase that stops early (the model's
    early stopping) is reported done when the next one starts, or at :meth:`close`."""

    def __init__(self, stream: TextIO, every: float = 10.0, clock: Callable[[], float] = time.monotonic) -> None:
        self.stream, self.every, self.clock = stream, every, clock
        self.start = clock()
        self._open: list[dict] = []

    def _line(self, text: str) -> None:
        secs = int(self.clock() - self.start)
        self.stream.write(f"[{secs // 60:3d}:{secs % 60:02d}] {text}\n")
        self.stream.flush()

    @staticmethod
    def _count(t: dict) -> str:
        extra = f" ({t['status']})" if t["status"] else ""
        return (f"{t['done']}/{t['total']}" if t["total"] else str(t["done"])) + extra

    def _finish(self, t: dict, word: str = "done") -> None:
        if t in self._open:
            self._open.remove(t)
            self._line(f"{t['label']}: {word} {self._count(t)}")

    def close(self, stopped: bool = False) -> None:
        """Report every phase still open as done, or as ``stopped`` when an error or Ctrl-C ended it
        (a log read later must not say ``initial data: done 1/6`` above the error)."""
        for t in list(self._open):
            self._finish(t, "stopped" if stopped else "done")

    def task(self, label: str, total: int | None) -> Callable[..., None]:
        self.close()
        t = {"label": label, "total": total, "done": 0, "last": self.clock(), "status": ""}
        self._open.append(t)
        self._line(f"{label}: start" + (f" ({total} steps)" if total and total > 1 else ""))

        def advance(n: int = 1, status: str | None = None) -> None:
            t["done"] += n
            if status:
                t["status"] = status
            if total is not None and t["done"] >= total:
                self._finish(t)
            elif t in self._open and self.clock() - t["last"] >= self.every:
                t["last"] = self.clock()
                self._line(f"{label}: {self._count(t)}")

        return advance
