"""Cycle ``k``'s evaluation in a forked child process while the parent trains cycle ``k + 1``.

Training is single-threaded, so on a machine with two or more cores one of them idles while a
model and a policy train; evaluation (100 starts x 2 modes of simulation) needs nothing that
cycle ``k + 1`` produces, and cycle ``k + 1`` needs nothing evaluation produces (data comes from
*collection*, not from evaluation). So ``stlctl train`` forks cycle ``k``'s evaluation into one
child process (one episode worker: the parent keeps the other core) and goes on; it waits for
the child before the next evaluation and at the end. The numbers are the same as in the
foreground, because every episode is reseeded from ``(seed, index, mode)``
(:mod:`stlctl.loop.parallel`), and the step is marked done only once the child has written
``eval.json``: an interruption loses at most the evaluation, which a resume redoes first.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import os
import signal
import time
from multiprocessing.connection import Connection
from typing import Any

from stlctl.loop.context import RunContext
from stlctl.loop.evaluate import CycleEval
from stlctl.loop.parallel import (
    EvaluationUserError,
    can_fork,
    child_failure,
    die_with_parent,
    report_to_parent,
    usable_cpus,
    worker_died,
)
from stlctl.loop.steps import eval_step

# A user error (a full disk, a damaged file) raised by a cycle's evaluation in the background: the
# same one-line error as from an evaluation worker, its message starting "cycle k's evaluation: ".
BackgroundEvalError = EvaluationUserError


def can_overlap(ctx: RunContext) -> bool:
    """Whether this run may evaluate beside training: the setting on, a CPU run (a forked child
    must not inherit a CUDA context), a second core and ``fork``."""
    return bool(ctx.cfg.eval_overlap) and ctx.cfg.device == "cpu" and usable_cpus() >= 2 and can_fork()


class BackgroundEval:
    """One cycle's ``eval_step`` in a child: :meth:`start`, then :meth:`join` (the record) or
    :meth:`cancel`. ``seconds`` is the child's wall time, ``waited`` the parent's wait in ``join``."""

    def __init__(self, ctx: RunContext, k: int) -> None:
        self.k = k
        self.seconds = self.waited = 0.0
        # silent (the parent's bars are the ones on screen) and one episode worker (the parent trains)
        self._ctx = dataclasses.replace(ctx, progress=None, timings={},
                                        cfg=dataclasses.replace(ctx.cfg, eval_workers=1))
        self._proc: Any = None
        self._conn: Connection | None = None

    def start(self) -> BackgroundEval:
        mpc = mp.get_context("fork")
        recv, send = mpc.Pipe(duplex=False)
        parent = os.getpid()
        self._proc = mpc.Process(target=self._child, args=(send, recv, parent), daemon=True,
                                 name=f"stlctl-eval-cycle-{self.k}")
        self._proc.start()
        send.close()  # only the child writes: its exit shows here as EOF
        self._conn = recv
        return self

    def _child(self, conn: Connection, parent_end: Connection, parent: int) -> None:
        """The child's whole life (it leaves by ``os._exit``: :func:`~stlctl.loop.parallel.report_to_parent`)."""
        import torch

        signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle: it stops us
        parent_end.close()
        torch.set_num_threads(1)
        die_with_parent(parent)

        def evaluate() -> tuple[dict[str, Any], float]:
            t0 = time.perf_counter()
            rec = eval_step(self._ctx, self.k, log=False)
            return rec.as_dict(), time.perf_counter() - t0

        report_to_parent(conn, evaluate)

    def join(self) -> CycleEval:
        """Wait for the child; its record, or its error raised here."""
        assert self._conn is not None and self._proc is not None, "join() before start()"
        t0 = time.perf_counter()
        try:
            msg = self._conn.recv()
        except EOFError:
            self._proc.join()
            msg = worker_died(self._ctx.robot, "the process", self._proc.exitcode)
        finally:
            self._proc.join()
            self._conn.close()
            self.waited = time.perf_counter() - t0
        if msg[0] != "done":
            raise child_failure(msg, f"cycle {self.k}'s evaluation: ", f"cycle {self.k}'s background evaluation")
        doc, self.seconds = msg[1]
        return CycleEval.from_dict(doc)

    def cancel(self) -> None:
        """Stop the child (the parent was interrupted or failed): the step stays to do."""
        if self._proc is not None and self._proc.is_alive():
            self._proc.terminate()
            self._proc.join(timeout=10.0)
            if self._proc.is_alive():
                self._proc.kill()
                self._proc.join()
        if self._conn is not None:
            self._conn.close()
