"""The steps of the alternating loop (paper Sec. IV), each a function of ``(ctx, cycle)``.

* ``init``: Alg. 1 before any model: ``N_0`` exploration runs with emergency stops;
* ``model``: train cycle ``k``'s dynamics model on all data (warm start from ``k - 1``), then
  calibrate cycle ``k``'s filter (:mod:`stlctl.loop.calibrate`);
* ``policy``: improve the policy through model ``k`` (Alg. 2);
* ``collect``: ``N_s`` runs of policy ``k`` through filter ``k``, appended to the data;
* ``eval``: cycle ``k`` on the system with and without the filter (``eval.json``, plots).

``init`` and ``collect`` also record the safety of their runs on the robot (violated rows, e-stops,
worst barrier; :mod:`stlctl.loop.collection`) in ``collection.json``.

A step writes its outputs atomically and the scheduler (:mod:`stlctl.loop.plan`) marks it done
afterwards, so an interrupted run redoes at most the step in progress; every step draws its
randomness from :class:`~stlctl.loop.seeds.Seeds` by ``(seed, cycle, step)`` alone, so a resumed
run gives the same numbers as an uninterrupted one.
"""

from __future__ import annotations

import json
import time
from typing import Any

import numpy as np
import torch

from stlctl.atomic import atomic_write_text, strict_json
from stlctl.learn import checkpoint
from stlctl.learn.improve import improve_policy, pool_sampler
from stlctl.learn.model import ModelDivergedError, train_model
from stlctl.loop import ensemble
from stlctl.loop.calibrate import OwnRunScores, calibrate, finite, prior_lambdas, recalibrate
from stlctl.loop.collection import record as record_collection
from stlctl.loop.context import RunContext
from stlctl.loop.controller import PolicyNominal, SafeController, cycle_filter
from stlctl.loop.curves import log_model_curve, log_policy_curve, plot_learning
from stlctl.loop.episode import Exploration, emergency_stop, run_episode
from stlctl.loop.evaluate import MODES, CycleEval, Evaluation, evaluate
from stlctl.loop.report import ENSEMBLE
from stlctl.loop.rundata import RunData
from stlctl.settings import SettingsError


class TrainingDivergedError(SettingsError):
    """Model training diverged: the settings (learning rate, data) need changing before resuming."""


def init_data(ctx: RunContext) -> None:
    """Alg. 1 before any model: N_0 exploration runs of T_0 steps, with emergency stops."""
    c, seeds = ctx.cfg, ctx.seeds
    seeds.seed_globals(0, "init")
    before = RunData.read(ctx.run).of("init")
    tick = ctx.tick("initial data (random controls)", c.n_init_runs)
    tick(len(before))
    amp = c.explore.amplitude
    for r in before:  # a resumed run continues the adaptation where it was
        amp = _adapt(ctx, amp, not r.estopped)
    stats = [(len(r.controls), r.estopped) for r in before]
    stop = emergency_stop(ctx.spec.barriers, ctx.robot, c.emergency_stop)
    e = c.explore
    system = ctx.robot.make_system()
    try:
        for i in range(len(before), c.n_init_runs):
            rng = seeds.init_run(i)
            x0 = system.sample_initial_state(rng)
            agent = SafeController(Exploration(ctx.robot, rng, amp, e.correlation, e.distribution, e.centre))
            ep = run_episode(system, x0, c.init_steps or ctx.steps, agent, stop, seeds.system_run(0, "init", i))
            ctx.run.append_run(ep.states, ep.controls, phase="init", cycle=0, index=i,
                               estop_step=ep.estop_step, amplitude=amp)
            stats.append((len(ep.controls), ep.estopped))
            amp = _adapt(ctx, amp, not ep.estopped)
            tick(1)
    finally:
        system.close()
    record_collection(ctx, 0)
    ctx.run.log("init_data", runs=len(stats), transitions=sum(n for n, _ in stats),
                estops=sum(s for _, s in stats), final_amplitude=amp)


def _adapt(ctx: RunContext, amp: float, survived: bool) -> float:
    e = ctx.cfg.explore
    if e.target_survival <= 0:
        return amp
    amp *= float(np.exp(0.5 * (float(survived) - e.target_survival)))
    return float(np.clip(amp, e.min_amplitude, e.amplitude))


def train_model_step(ctx: RunContext, k: int) -> dict[str, Any]:
    """Cycle ``k``'s model on every transition so far, then cycle ``k``'s filter calibration."""
    cfg, seeds = ctx.cfg, ctx.seeds
    seeds.seed_globals(k, "model")
    data = RunData.read(ctx.run)
    trans = data.transitions()
    model = ctx.load_model(k - 1) if k > 1 else ctx.new_model()
    model.to(cfg.device)
    tick = ctx.tick(f"cycle {k}: model ({len(trans)} transitions)", cfg.model.max_epochs)
    try:
        stats = train_model(model, trans.to(cfg.device), cfg.model,
                            lambda ep, tr, v: tick(1, f"loss {tr:.3g}, held-out {v:.3g}"),
                            generator=seeds.torch(k, "model"), val_mask=data.held_out(seeds, cfg.model.val_fraction))
    except ModelDivergedError as exc:
        raise TrainingDivergedError(f"{exc}\nThe last finished checkpoint is kept; fix the settings and "
                                    "resume.") from None
    model.cpu()
    checkpoint.save(model, ctx.run.cycle(k).model, {"cycle": k, "transitions": len(trans)})
    members: dict[str, Any] = {}
    if ensemble.wanted(ctx, k):
        fit_members = ctx.tick(f"cycle {k}: filter ensemble ({ctx.cfg.cbf.ensemble} models)", ctx.cfg.cbf.ensemble)
        t0 = time.perf_counter()
        ensemble.fit_members(ctx, k, data, lambda: fit_members(1))
        # its own wall time: what the filter ensemble costs, beside the paper's model's ``seconds``
        members = {"ensemble_members": ctx.cfg.cbf.ensemble, "ensemble_seconds": time.perf_counter() - t0}
        ctx.timings[ENSEMBLE] = ctx.timings.get(ENSEMBLE, 0.0) + members["ensemble_seconds"]
    calibrate(ctx, k, data)
    flat = {**_scalars(stats), **members}
    ctx.run.log("model", cycle=k, transitions=len(trans), **flat)
    log_model_curve(ctx.run, k, finite(stats))
    return flat


def improve_policy_step(ctx: RunContext, k: int) -> dict[str, Any]:
    """Cycle ``k``'s policy through model ``k`` (Alg. 2), warm-started from policy ``k - 1``."""
    cfg, seeds = ctx.cfg, ctx.seeds
    seeds.seed_globals(k, "policy")
    model = ctx.load_model(k)
    policy = ctx.load_policy(k - 1) if k > 1 else ctx.new_policy()
    if k == 1:  # input standardisation from the first data set, then fixed (warm starts stay valid)
        data = RunData.read(ctx.run).transitions()
        policy.set_normalisation(data.X.mean(0), data.X.std(0), cfg.policy.min_std)
        del data
    tick = ctx.tick(f"cycle {k}: policy", cfg.improve.max_iterations)
    device = torch.device(cfg.device)
    model.to(device)
    policy.to(device)
    stats = improve_policy(policy, model, ctx.spec, ctx.robot, pool_sampler(_start_pool(ctx, k)), cfg.improve,
                           progress=lambda it, j, best: tick(1, f"objective {j:.3g}"),
                           generator=seeds.torch(k, "policy", device),
                           rng=seeds.policy_rollouts(k))
    policy.cpu()
    checkpoint.save(policy, ctx.run.cycle(k).policy, {"cycle": k})
    curves = {key: stats.pop(key) for key in ("val_curve", "objective", "objective_ema", "grad_norm")
              if isinstance(stats.get(key), list)}
    atomic_write_text(ctx.run.cycle(k).policy_curve, json.dumps(finite(curves)))
    flat = _scalars(stats)
    ctx.run.log("policy", cycle=k, **flat)
    log_policy_curve(ctx.run, k, finite(curves))
    plot_learning(ctx.run, k, ctx.run.plots / f"cycle{k:03d}_learning.png")
    return flat


def _start_pool(ctx: RunContext, k: int, size: int = 4096) -> np.ndarray:
    system = ctx.robot.make_system()
    try:
        rng = ctx.seeds.start_pool(k)
        return np.stack([system.sample_initial_state(rng) for _ in range(size)])
    finally:
        system.close()


def collect_step(ctx: RunContext, k: int) -> None:
    """N_s runs of policy ``k`` through filter ``k``; every transition appended to the data."""
    c, seeds = ctx.cfg, ctx.seeds
    seeds.seed_globals(k, "collect")
    collected = [(r.states, r.controls) for r in RunData.read(ctx.run).of("collect", k)]
    done = len(collected)
    tick = ctx.tick(f"cycle {k}: collect with filter", c.runs_per_cycle)
    tick(done)
    stop = emergency_stop(ctx.spec.barriers, ctx.robot, c.emergency_stop)
    system = ctx.robot.make_system()
    try:
        agent = SafeController.for_cycle(ctx, k)
        prior = prior_lambdas(ctx, k, agent.filter)
        every = c.cbf.recalibrate_every if c.cbf.calibrate and ctx.spec.barriers else 0
        scores = OwnRunScores(ctx, k) if every else None
        for i in range(done, c.runs_per_cycle):
            if scores is not None and i and (i % every == 0 or i == done) and (n := i // every * every):
                # from the first n runs alone, so a resumed collection recalibrates as an unbroken one
                recalibrate(ctx, k, agent.filter, scores, collected[:n], prior)
            x0 = system.sample_initial_state(seeds.collect_run(k, i))
            # the filter's masks from the run's own seed: a resumed collection gives the same runs
            agent.reset(seeds.collect_filter(k, i))
            ep = run_episode(system, x0, ctx.steps, agent, stop, seeds.system_run(k, "collect", i))
            ctx.run.append_run(ep.states, ep.controls, phase="collect", cycle=k, index=i, estop_step=ep.estop_step)
            collected.append((ep.states, ep.controls))
            tick(1)
    finally:
        system.close()
    record_collection(ctx, k)


def evaluate_cycle(ctx: RunContext, k: int, episodes: int | None = None) -> tuple[CycleEval, Evaluation]:
    """Cycle ``k``'s policy on the system, with and without the filter; writes nothing."""
    seeds = ctx.seeds
    seeds.seed_globals(k, "eval")
    episodes = episodes or ctx.cfg.eval_episodes
    policy, model = ctx.load_policy(k), ctx.load_model(k)

    def make_agent(mode: str) -> SafeController:
        return SafeController(PolicyNominal(policy), cycle_filter(ctx, model, k) if mode == "cbf" else None, k)

    # the data cycle k's policy was trained on and collected: no later cycle's runs (which a
    # background evaluation may see appear meanwhile, or a re-evaluation find on disk)
    data = [r for r in RunData.read(ctx.run).runs if r.cycle <= k]  # init runs are cycle 0
    tick = ctx.tick(f"cycle {k}: evaluate ({episodes} starts x 2)", 2 * episodes)
    res = evaluate(ctx.spec, ctx.robot, make_agent, episodes, seeds.evaluation(k), MODES, ctx.cfg.emergency_stop,
                   tick, workers=ctx.cfg.eval_workers)
    return CycleEval(k, res.stats, len(data), sum(len(r.controls) for r in data)), res


def eval_step(ctx: RunContext, k: int, log: bool = True) -> CycleEval:
    """The loop's evaluation of cycle ``k``: ``eval.json``, a metrics line (unless ``log`` is off: a
    background evaluation leaves it to the scheduler, which owns ``metrics.jsonl``'s order) and the plots."""
    rec, res = evaluate_cycle(ctx, k)
    pol = [m for m in ctx.run.metrics() if m.get("event") == "policy" and m.get("cycle") == k]
    if pol and "predicted_success" in pol[-1]:
        rec.predicted_success = pol[-1]["predicted_success"]
    doc = rec.as_dict()
    atomic_write_text(ctx.run.cycle(k).eval_json, strict_json(doc, indent=2))  # non-finite -> null
    if log:
        ctx.run.log("eval", **doc)
    from stlctl.loop.plots import plot_cycle

    plot_cycle(ctx, k, res.episodes)
    return rec


def _scalars(stats: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in stats.items() if isinstance(v, (int, float, str, bool))}

