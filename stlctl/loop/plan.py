"""The one scheduler of a run: which steps, in which order, and which of them are still to do.

``stlctl train`` runs every pending step (:func:`advance` with no limit); the single-step
commands (``collect``, ``train-model``, ``train-policy``, ``eval``) run the next pending step if it
is of their kind and refuse otherwise, naming the step that comes first. Either way a step is
marked done in ``state.json`` only after its outputs are written, and its wall time goes to
``metrics.jsonl`` (``event: step``) and ``ctx.timings``.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Collection
from dataclasses import dataclass
from typing import Any

from stlctl.errors import UserError
from stlctl.loop.background import BackgroundEval, can_overlap
from stlctl.loop.context import RunContext
from stlctl.loop.evaluate import CycleEval
from stlctl.loop.report import BESIDE
from stlctl.loop.steps import collect_step, eval_step, improve_policy_step, init_data, train_model_step

KINDS = ("init", "model", "policy", "collect", "eval")


class StepOrderError(UserError):
    """A single-step command was asked for a step that is not the run's next one."""


@dataclass(frozen=True)
class Step:
    kind: str  # one of KINDS
    cycle: int  # 0 for the initial data

    @property
    def name(self) -> str:
        """The step's name in ``state.json``: ``model:2``."""
        return f"{self.kind}:{self.cycle}"


def plan(cycles: int) -> list[Step]:
    """The steps in order. The last cycle collects nothing: no later model would use its data
    (the paper's accounting: 100 + 4 x 20 = 180 Baxter runs over 5 cycles)."""
    out = [Step("init", 0)]
    for k in range(1, cycles + 1):
        out += [Step("model", k), Step("policy", k)] + ([Step("collect", k)] if k < cycles else []) + [Step("eval", k)]
    return out


def pending(ctx: RunContext) -> list[Step]:
    """The steps of the run not yet done, in order."""
    done = set(ctx.run.state()["done"])
    return [s for s in plan(ctx.cfg.cycles) if s.name not in done]


def run_step(ctx: RunContext, step: Step) -> Any:
    """Run one step (whatever the state says) and return what it returns; marks nothing."""
    if step.kind == "init":
        return init_data(ctx)
    fn: dict[str, Callable[[RunContext, int], Any]] = {
        "model": train_model_step, "policy": improve_policy_step, "collect": collect_step, "eval": eval_step}
    return fn[step.kind](ctx, step.cycle)


def advance(ctx: RunContext, kinds: Collection[str] | None = None, count: int | None = None,
            on_eval: Callable[[CycleEval], None] | None = None) -> list[Step]:
    """Run the pending steps in order: all of them, or up to ``count``; with ``kinds``, only steps
    of those kinds (the next step being of another kind is a :class:`StepOrderError` when nothing
    has run yet, and the end of the work otherwise). Returns the steps run.

    A whole run (no ``kinds``, no ``count``) evaluates every cycle but the last in the background
    while the next one trains, when :func:`~stlctl.loop.background.can_overlap` allows
    (``eval_overlap``); such an evaluation is marked done, logged and passed to ``on_eval`` when
    the next evaluation is due or the work ends, so ``ran`` lists it out of plan order."""
    ran: list[Step] = []
    overlap = kinds is None and count is None and can_overlap(ctx)
    todo = pending(ctx)
    behind: BackgroundEval | None = None
    try:
        for i, step in enumerate(todo):
            if kinds is not None and step.kind not in kinds:
                if ran:
                    break
                raise StepOrderError(f"the next step of {ctx.run.path} is {step.kind} (cycle {step.cycle}); "
                                     "run that first")
            if step.kind == "eval" and behind is not None:
                _finish(ctx, behind, ran, on_eval)
                behind = None
            if overlap and step.kind == "eval" and any(s.kind == "model" for s in todo[i + 1:]):
                behind = BackgroundEval(ctx, step.cycle).start()
                continue
            t0 = time.perf_counter()
            result = run_step(ctx, step)
            _done(ctx, step, time.perf_counter() - t0, ran)
            if step.kind == "eval" and on_eval is not None:
                on_eval(result)
            if count is not None and len(ran) >= count:
                break
        if behind is not None:
            _finish(ctx, behind, ran, on_eval)
            behind = None
    finally:
        if behind is not None:  # interrupted or failed meanwhile: the evaluation stays to do
            behind.cancel()
    return ran


def _done(ctx: RunContext, step: Step, seconds: float, ran: list[Step], **extra: Any) -> None:
    ctx.timings[step.kind] = ctx.timings.get(step.kind, 0.0) + seconds
    ctx.run.log("step", step=step.kind, cycle=step.cycle, seconds=round(seconds, 3), **extra)
    ctx.run.mark_done(step.name)
    ran.append(step)


def _finish(ctx: RunContext, behind: BackgroundEval, ran: list[Step],
            on_eval: Callable[[CycleEval], None] | None) -> None:
    """A background evaluation's record: its step marked done, its wall time logged with the part
    that ran beside training (``overlapped``), then ``on_eval``."""
    tick = ctx.tick(f"cycle {behind.k}: evaluate ({ctx.cfg.eval_episodes} starts x 2), run in the background "
                    f"beside cycle {behind.k + 1}'s training", 1)
    rec = behind.join()
    tick(1)
    ctx.run.log("eval", **rec.as_dict())
    beside = max(0.0, behind.seconds - behind.waited)
    ctx.timings[BESIDE] = ctx.timings.get(BESIDE, 0.0) + beside
    _done(ctx, Step("eval", behind.k), behind.seconds, ran, overlapped=round(beside, 3))
    if on_eval is not None:
        on_eval(rec)
