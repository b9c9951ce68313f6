"""Evaluation episodes spread over worker processes, with results independent of the worker count.

Evaluating a cycle (100 starts x 2 modes) is a large share of a run, and the training itself is
single-threaded, so the other cores idle meanwhile. Episodes are independent: each worker process
builds its own system and agents and runs a contiguous chunk of the episode indices in every
mode, sending every finished :class:`~stlctl.loop.episode.Episode` back over a pipe.

Workers are *forked* so the factories (closures over a model and a policy) need no pickling: the
job is left in a module variable just before forking and each child reads its copy. Where fork
is unavailable (or this process may not have children) the episodes run in this process.

Determinism: before each episode the agent is reseeded (``reseed(controller seed, filter seed)``,
if it has that method) from ``(seed, index, mode)`` alone (:func:`stlctl.loop.seeds.episode_seeds`),
and so is the system's own randomness (a user's stochastic system), from ``(seed, index)``, so an
episode's result is the same whichever process runs it and whatever ran before it there.
"""

from __future__ import annotations

import contextlib
import multiprocessing as mp
import os
import traceback
from collections.abc import Callable
from dataclasses import dataclass
from multiprocessing.connection import Connection, wait
from typing import Any

import numpy as np
import torch

from stlctl.errors import UserError
from stlctl.loop.episode import Agent, Episode, emergency_stop, run_episode
from stlctl.loop.seeds import episode_seeds, episode_system_seed
from stlctl.robots.descriptor import RobotSpec
from stlctl.robots.system import System, systems
from stlctl.spec import Spec

MAX_AUTO_WORKERS = 4  # beyond this the fork and per-worker setup (filter, solver) outweigh the gain


class EvaluationWorkerError(RuntimeError):
    """An evaluation worker raised (the message carries its traceback) or died without reporting."""


class EvaluationUserError(UserError):
    """A user error raised in an evaluation worker (a user's system returned a NaN state), with the
    worker's message: one line, as when the same episode runs in this process."""


@dataclass
class EvalJob:
    """Everything a worker needs; reaches the children by fork, never by pickling."""

    spec: Spec
    robot: RobotSpec
    make_agent: Callable[[str], Agent]  # mode -> a fresh agent (cbf: through the filter)
    modes: list[str]
    x0s: list[np.ndarray]
    seed: int
    emergency_stop: bool


_JOB: EvalJob | None = None  # set by the parent only while it forks workers
_PARENT_ENDS: list[Connection] = []  # the parent's read ends so far: each child closes its copies
_PARENT_PID = 0  # the evaluating process, for its workers' watchdog


def die_with_parent(parent: int) -> None:
    """Make this worker exit when the parent dies, even by ``kill -9`` (no orphan blocks on a pipe).

    Linux: ``prctl(PR_SET_PDEATHSIG, SIGKILL)``; everywhere: a watchdog thread polling the parent
    pid (a parent that died before the prctl, or a system without it).
    """
    import signal
    import threading
    import time

    with contextlib.suppress(Exception):
        import ctypes

        ctypes.CDLL(None, use_errno=True).prctl(1, signal.SIGKILL, 0, 0, 0)  # 1 = PR_SET_PDEATHSIG

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=watch, name="stlctl-parent-watch", daemon=True).start()


def usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1


def worker_count(requested: int, episodes: int) -> int:
    """Processes to use: ``requested`` (0 = ``min(usable CPUs, 4)``), never more than the episodes."""
    if requested < 0:
        raise ValueError(f"eval_workers must be >= 0 (0 = automatic), got {requested}")
    if requested == 0:
        requested = min(usable_cpus(), MAX_AUTO_WORKERS)
    return max(1, min(requested, episodes))


def can_fork() -> bool:
    return "fork" in mp.get_all_start_methods() and not mp.current_process().daemon


def run_chunk(job: EvalJob, system: System, lo: int, hi: int, emit: Callable[[str, int, Episode], None]) -> None:
    """Episodes ``lo..hi-1`` in every mode on ``system``, each passed to ``emit(mode, index, episode)``."""
    stop = emergency_stop(job.spec.barriers, job.robot, job.emergency_stop)
    for mode in job.modes:
        agent = job.make_agent(mode)
        reseed = getattr(agent, "reseed", None)
        for i in range(lo, hi):
            if callable(reseed):
                reseed(*episode_seeds(job.seed, i, mode))
            emit(mode, i, run_episode(system, job.x0s[i], job.spec.horizon, agent, stop,
                                      seed=episode_system_seed(job.seed, i)))


def run_episodes(job: EvalJob, workers: int = 1,
                 progress: Callable[[int], None] | None = None) -> dict[str, list[Episode]]:
    """Every episode of ``job`` by mode, in index order; ``progress(1)`` per finished episode."""
    n = len(job.x0s)
    runs: dict[str, list[Any]] = {mode: [None] * n for mode in job.modes}

    def store(mode: str, i: int, ep: Episode) -> None:
        runs[mode][i] = ep
        if progress is not None:
            progress(1)

    workers = worker_count(workers, n)
    if workers > 1 and can_fork():
        _run_forked(job, workers, store)
    else:
        system = job.robot.make_system()
        try:
            run_chunk(job, system, 0, n, store)
        finally:
            system.close()
    return runs


def report_to_parent(conn: Connection, work: Callable[[], Any]) -> None:
    """A forked child's life after its setup: ``("done", work())`` on ``conn``, or ``("user", message)``
    for a user error, or ``("error", traceback)``; then it leaves by ``os._exit``.

    ``os._exit``, because the fork copied the parent's locks in whatever state its other threads
    held them (a progress display, logging), and the normal exit path (flushing a redirected
    ``sys.stdout``, finalisers) could wait on one forever.
    """
    code = 1
    try:
        conn.send(("done", work()))
        code = 0
    except UserError as exc:
        with contextlib.suppress(Exception):
            conn.send(("user", str(exc)))
    except BaseException:  # everything goes back to the parent, which raises
        with contextlib.suppress(Exception):
            conn.send(("error", traceback.format_exc()))
    finally:
        conn.close()
        os._exit(code)


def worker_died(robot: RobotSpec, what: str, exitcode: int | None) -> tuple[str, str]:
    """The failure message of a child that ended without reporting (for :func:`child_failure`): the user's
    when it ran a user's system, whose code (an extension's segfault, ``os._exit``) most likely ended
    it, not stlctl's (no "bug in stlctl" traceback); stlctl's otherwise."""
    how = f"was killed by signal {-exitcode}" if exitcode is not None and exitcode < 0 else f"exited (code {exitcode})"
    cls = systems().get(robot.system)
    if cls is not None and hasattr(cls, "user_cls"):  # robots/user_system.py's adapter
        return ("user", f"{what} {how} without reporting while it ran system {cls.label}: code of that system (or "
                "a library it calls) ended the process")
    return ("error", f"{what} {how} without reporting")


def child_failure(msg: tuple, user_prefix: str, what: str) -> Exception:
    """The exception for a child's failure message: its user error as one line (after
    ``user_prefix``), anything else as a bug report saying ``what`` failed, with the child's traceback."""
    if msg[0] == "user":
        return EvaluationUserError(f"{user_prefix}{msg[1]}")
    return EvaluationWorkerError(f"{what} failed in a worker process:\n{msg[1]}")


def _worker(lo: int, hi: int, conn: Connection) -> None:
    """A child's whole life: its chunk, one message per episode, then ``done`` (or what went wrong)."""
    torch.set_num_threads(1)  # one process per core; torch's own threads would fight the others
    for end in _PARENT_ENDS:  # copies of the parent's read ends (ours and earlier siblings'): were they
        end.close()  # left open, a dead parent would not break our pipe and a full one would block forever
    die_with_parent(_PARENT_PID)

    def chunk() -> None:
        job = _JOB
        if job is None:
            raise RuntimeError("evaluation worker started without a job (not forked by run_episodes?)")
        system = job.robot.make_system()
        try:
            run_chunk(job, system, lo, hi, lambda mode, i, ep: conn.send(("episode", mode, i, ep)))
        finally:
            system.close()

    report_to_parent(conn, chunk)


def _run_forked(job: EvalJob, workers: int, store: Callable[[str, int, Episode], None]) -> None:
    global _JOB, _PARENT_PID
    ctx = mp.get_context("fork")
    chunks = [(int(c[0]), int(c[-1]) + 1) for c in np.array_split(np.arange(len(job.x0s)), workers) if len(c)]
    procs: dict[Connection, tuple[Any, int, int]] = {}
    _JOB = job
    _PARENT_PID = os.getpid()
    try:
        for lo, hi in chunks:
            recv, send = ctx.Pipe(duplex=False)
            _PARENT_ENDS[:] = [*procs, recv]
            proc = ctx.Process(target=_worker, args=(lo, hi, send), name=f"stlctl-eval-{lo}-{hi - 1}", daemon=True)
            proc.start()
            send.close()  # only the child holds the write end now: its exit shows as EOF here
            procs[recv] = (proc, lo, hi)
        _JOB = None
        _PARENT_ENDS.clear()
        pending = dict(procs)
        while pending:
            for conn in wait(list(pending)):
                proc, lo, hi = pending[conn]
                try:
                    msg = conn.recv()
                except EOFError:
                    proc.join()
                    died = worker_died(job.robot, f"the evaluation worker for episodes {lo}..{hi - 1}", proc.exitcode)
                    raise child_failure(died, "", f"evaluation of episodes {lo}..{hi - 1}") from None
                if msg[0] == "episode":
                    store(msg[1], msg[2], msg[3])
                elif msg[0] == "done":
                    del pending[conn]
                else:
                    raise child_failure(msg, "", f"evaluation of episodes {lo}..{hi - 1}")
    finally:
        _JOB = None
        _PARENT_ENDS.clear()
        for proc, _, _ in procs.values():
            if proc.is_alive():
                proc.terminate()
        for proc, _, _ in procs.values():
            proc.join(timeout=10.0)
            if proc.is_alive():  # SIGTERM ignored: no zombie may outlive the evaluation
                proc.kill()
                proc.join()
        for conn in procs:
            conn.close()
