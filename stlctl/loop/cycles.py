"""The alternating loop (paper Sec. IV): initial data, then cycles of
model -> policy -> collect (with the filter) -> evaluate, resumable step by step.

Each step is recorded in the run directory's ``state.json`` when it finishes; its outputs are
written atomically before that, so an interrupted run redoes at most the step in progress.
Every step draws its randomness from ``(seed, cycle, step)`` alone, which makes a resumed run
produce the same numbers as an uninterrupted one.
"""

from __future__ import annotations

import json
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np
import torch

from stlctl.evaluate import evaluate
from stlctl.learn import checkpoint
from stlctl.learn.model import DynamicsModel, Transitions, train_model
from stlctl.learn.policy import FastPolicy, LSTMPolicy
from stlctl.loop.collect import Exploration, run_episode
from stlctl.loop.config import TrainConfig
from stlctl.robots.descriptor import RobotSpec
from stlctl.runs import RunDir, atomic_write_text
from stlctl.safety.calibration import normalised_scores, row_lambdas
from stlctl.safety.cbf import CBFFilter, model_callables
from stlctl.spec import Spec

STEP_IDS = {"init": 0, "model": 1, "policy": 2, "collect": 3, "eval": 4}


class Progress(Protocol):
    """Where long steps report progress (the CLI draws rich bars; tests pass nothing)."""

    def task(self, label: str, total: int | None) -> Callable[[int], None]: ...


def step_seed(seed: int, cycle: int, step: str) -> list[int]:
    return [int(seed), int(cycle), STEP_IDS[step]]


def seed_int(seed: int, cycle: int, step: str) -> int:
    return int(np.random.SeedSequence(step_seed(seed, cycle, step)).generate_state(1)[0])


def torch_generator(seed: int, cycle: int, step: str) -> torch.Generator:
    g = torch.Generator()
    g.manual_seed(seed_int(seed, cycle, step))
    return g


def seed_everything(seed: int, cycle: int, step: str) -> None:
    """The one place that seeds the global RNGs (network initialisation, nn.Dropout) per step, so
    a step gives the same result whether the run was interrupted before it or not."""
    torch.manual_seed(seed_int(seed, cycle, step))
    np.random.seed(seed_int(seed, cycle, step) % 2**32)


class PolicyController:
    """Adapter: the fast single-step policy as a ``Controller`` (hidden state reset per run)."""

    def __init__(self, policy: LSTMPolicy) -> None:
        self.fast = FastPolicy(policy)

    def reset(self) -> None:
        self.fast.reset()

    def __call__(self, x: np.ndarray, t: int) -> np.ndarray:
        return self.fast(x)


@dataclass
class Trainer:
    run: RunDir
    spec: Spec
    robot: RobotSpec
    cfg: TrainConfig
    progress: Progress | None = None
    log: Callable[[str], None] = print
    timings: dict[str, float] = field(default_factory=dict)

    # ------------------------------------------------------------ helpers
    @property
    def steps(self) -> int:
        return self.spec.horizon

    def transitions(self) -> Transitions:
        xs, us, xn = [], [], []
        for states, controls, _ in self.run.iter_runs():
            if len(controls):
                xs.append(states[:-1])
                us.append(controls)
                xn.append(states[1:])
        if not xs:
            raise RuntimeError(f"{self.run.path} holds no transitions yet; run the initial collection first")
        f = torch.float32
        return Transitions(torch.as_tensor(np.concatenate(xs), dtype=f), torch.as_tensor(np.concatenate(us), dtype=f),
                           torch.as_tensor(np.concatenate(xn), dtype=f))

    def val_mask(self) -> torch.Tensor:
        """Held-out transitions for the model's early stopping, in :meth:`transitions` order.

        Each transition's side is drawn from its run's identity (phase, cycle, index) and the seed
        alone, so a transition never moves from the held-out side to the training side (or back)
        as the data grows: a warm-started model is never validated on points it was fitted to."""
        phases = {"init": 0, "collect": 1}
        parts = []
        for _, controls, meta in self.run.iter_runs():
            if len(controls):
                key = [int(self.cfg.seed), phases.get(str(meta.get("phase")), 2), int(meta.get("cycle", 0)),
                       int(meta.get("index", 0)), 11]
                parts.append(np.random.default_rng(key).random(len(controls)) < self.cfg.model.val_fraction)
        return torch.as_tensor(np.concatenate(parts)) if parts else torch.zeros(0, dtype=torch.bool)

    def new_model(self) -> DynamicsModel:
        m = self.cfg.model
        return DynamicsModel(self.robot.n_state, self.robot.n_control, m.hidden, m.dropout, self.robot.sincos_pairs)

    def new_policy(self) -> LSTMPolicy:
        p = self.cfg.policy
        return LSTMPolicy(self.robot.n_state, self.robot.n_control, self.robot.u_low, self.robot.u_high,
                          p.layers, p.width, p.head_gain)

    def load_model(self, k: int) -> DynamicsModel:
        return checkpoint.load_model(self.run.cycle_dir(k) / "model.pt").eval()

    def load_policy(self, k: int) -> LSTMPolicy:
        return checkpoint.load_policy(self.run.cycle_dir(k) / "policy.pt").eval()

    def make_filter(self, model: DynamicsModel, k: int, step: str) -> CBFFilter:
        """The CBF filter on the deterministic model with moment-matched uncertainty; from cycle 2
        on, each row's lambda comes from ``cycles/k/calibration.json`` (:meth:`calibrate`)."""
        dynamics, covariance = model_callables(model, self.cfg.cbf.n_z, torch_generator(self.cfg.seed, k, step))
        filt = CBFFilter(self.spec.barriers, self.robot, dynamics, covariance, self.cfg.cbf)
        lam = self.calibration(k)
        if lam is not None:
            filt.set_row_lambdas(lam)
        return filt

    def calibration(self, k: int) -> np.ndarray | None:
        """Per-row lambda of cycle ``k``'s filter, or None (calibration off, or cycle 1)."""
        p = self.run.cycle_dir(k) / "calibration.json"
        if not self.cfg.cbf.calibrate or not p.exists():
            return None
        lam = json.loads(p.read_text()).get("lam_rows")  # runs before format 2 stored a state scale
        return None if lam is None else np.asarray(lam, dtype=np.float64)

    def calibrate(self, k: int) -> None:
        """Per-row lambda for cycle ``k`` (see :mod:`stlctl.safety.calibration`): model ``k - 1``'s
        normalised one-step barrier errors on the runs its own policy collected, which it was not
        trained on and which go where the next policy will go. Cycle 1 has no such runs."""
        if k < 2 or not self.cfg.cbf.calibrate:
            return
        runs = [(s, u) for s, u, m in self.run.iter_runs()
                if m.get("phase") == "collect" and m.get("cycle") == k - 1 and len(u)]
        if not runs or not self.spec.barriers:
            return
        filt = self.make_filter(self.load_model(k - 1), k, "model")  # its lambdas play no part in the scores
        scores = normalised_scores(filt, runs)
        lam = row_lambdas(scores, self.cfg.cbf.lam, self.cfg.cbf.calibrate_delta)
        with warnings.catch_warnings():  # a row without any finite score (never active) gives NaN, as meant
            warnings.simplefilter("ignore", RuntimeWarning)
            q = np.nanquantile(scores, [0.5, 0.9, 0.99], axis=0)
        atomic_write_text(self.run.cycle_dir(k) / "calibration.json", json.dumps(_finite({
            "lam_rows": lam.tolist(), "rows": [b.label or b.kind for b in self.spec.barriers],
            "delta": self.cfg.cbf.calibrate_delta, "transitions": len(scores),
            "score_quantiles": {"0.5": q[0].tolist(), "0.9": q[1].tolist(), "0.99": q[2].tolist()}}), indent=2))
        self.run.log("calibration", cycle=k, transitions=len(scores), lam_rows=[round(float(v), 3) for v in lam])

    def _tick(self, label: str, total: int | None = None) -> Callable[[int], None]:
        if self.progress is None:
            return lambda n=1: None
        return self.progress.task(label, total)

    # ------------------------------------------------------------ steps
    def step_init(self) -> None:
        """Alg. 1 before any model: N_0 exploration runs of T_0 steps, with emergency stops."""
        seed_everything(self.cfg.seed, 0, "init")
        c = self.cfg
        steps = c.init_steps or self.steps
        done = sum(1 for _, _, meta in self.run.iter_runs() if meta.get("phase") == "init")
        tick = self._tick("initial data (random controls)", c.n_init_runs)
        tick(done)
        e = c.explore
        amp = e.amplitude
        for _, _, meta in self.run.iter_runs():  # a resumed run continues the adaptation where it was
            if meta.get("phase") == "init":
                amp = self._adapt(amp, meta.get("estop_step") is None)
        system = self.robot.make_system()
        try:
            for i in range(done, c.n_init_runs):
                rng = np.random.default_rng([*step_seed(c.seed, 0, "init"), i])
                x0 = system.sample_initial_state(rng)
                ctrl = Exploration(self.robot, rng, amp, e.correlation, e.distribution, e.centre)
                ep = run_episode(system, self.robot, x0, steps, ctrl, self.spec.barriers, None, c.emergency_stop)
                self.run.append_run(ep.states, ep.controls, phase="init", cycle=0, index=i,
                                    estop_step=ep.estop_step, amplitude=amp)
                amp = self._adapt(amp, not ep.estopped)
                tick(1)
        finally:
            system.close()
        runs = [(len(u), m) for _, u, m in self.run.iter_runs() if m.get("phase") == "init"]
        self.run.log("init_data", runs=len(runs), transitions=sum(n for n, _ in runs),
                     estops=sum(m.get("estop_step") is not None for _, m in runs),
                     final_amplitude=amp)

    def _adapt(self, amp: float, survived: bool) -> float:
        e = self.cfg.explore
        if e.target_survival <= 0:
            return amp
        amp *= float(np.exp(0.5 * (float(survived) - e.target_survival)))
        return float(np.clip(amp, e.min_amplitude, e.amplitude))

    def step_model(self, k: int) -> dict[str, Any]:
        seed_everything(self.cfg.seed, k, "model")
        data = self.transitions()
        model = self.load_model(k - 1) if k > 1 else self.new_model()
        model.to(self.cfg.device)
        tick = self._tick(f"cycle {k}: model ({len(data)} transitions)", self.cfg.model.max_epochs)
        stats = train_model(model, _to(data, self.cfg.device), self.cfg.model, lambda *a: tick(1),
                            generator=torch_generator(self.cfg.seed, k, "model"),
                            val_mask=self.val_mask())
        model.cpu()
        checkpoint.save(model, self.run.cycle_dir(k) / "model.pt", {"cycle": k, "transitions": len(data)})
        self.calibrate(k)
        stats = {k_: v for k_, v in stats.items() if isinstance(v, (int, float, str, bool))}
        self.run.log("model", cycle=k, transitions=len(data), **stats)
        return stats

    def step_policy(self, k: int) -> dict[str, Any]:
        seed_everything(self.cfg.seed, k, "policy")
        from stlctl.learn.improve import improve_policy, pool_sampler

        model = self.load_model(k)
        policy = self.load_policy(k - 1) if k > 1 else self.new_policy()
        if k == 1:  # input standardisation from the first data set, then fixed (warm starts stay valid)
            data = self.transitions()
            policy.set_normalisation(data.X.mean(0), data.X.std(0), self.cfg.policy.min_std)
            del data
        tick = self._tick(f"cycle {k}: policy", self.cfg.improve.max_iterations)
        device = torch.device(self.cfg.device)
        model.to(device)
        policy.to(device)
        gen = torch.Generator(device=device)  # dropout masks are drawn where the model lives
        gen.manual_seed(seed_int(self.cfg.seed, k, "policy"))
        stats = improve_policy(policy, model, self.spec, self.robot, pool_sampler(self.initial_state_pool(k)),
                               self.cfg.improve, progress=lambda *a: tick(1), generator=gen,
                               rng=np.random.default_rng(step_seed(self.cfg.seed, k, "policy")))
        policy.cpu()
        checkpoint.save(policy, self.run.cycle_dir(k) / "policy.pt", {"cycle": k})
        curves = {key: stats.pop(key) for key in ("val_curve", "objective", "objective_ema", "grad_norm")
                  if isinstance(stats.get(key), list)}
        atomic_write_text(self.run.cycle_dir(k) / "policy_curve.json", json.dumps(_finite(curves)))
        flat = {k_: v for k_, v in stats.items() if isinstance(v, (int, float, str, bool))}
        self.run.log("policy", cycle=k, **flat)
        return flat

    def initial_state_pool(self, k: int, size: int = 4096) -> np.ndarray:
        system = self.robot.make_system()
        try:
            rng = np.random.default_rng([*step_seed(self.cfg.seed, k, "policy"), 7])
            return np.stack([system.sample_initial_state(rng) for _ in range(size)])
        finally:
            system.close()

    def step_collect(self, k: int) -> None:
        """N_s runs of the policy through the filter; every transition appended to the data."""
        seed_everything(self.cfg.seed, k, "collect")
        c = self.cfg
        model, policy = self.load_model(k), self.load_policy(k)
        done = sum(1 for _, _, m in self.run.iter_runs() if m.get("phase") == "collect" and m.get("cycle") == k)
        tick = self._tick(f"cycle {k}: collect with filter", c.runs_per_cycle)
        tick(done)
        system = self.robot.make_system()
        ctrl, filt = PolicyController(policy), self.make_filter(model, k, "collect")
        try:
            for i in range(done, c.runs_per_cycle):
                rng = np.random.default_rng([*step_seed(c.seed, k, "collect"), i])
                # the filter's masks from the run's own seed: a resumed collection gives the same runs
                filt.reseed(int(np.random.SeedSequence([*step_seed(c.seed, k, "collect"), i, 1]).generate_state(1)[0]))
                ep = run_episode(system, self.robot, system.sample_initial_state(rng), self.steps, ctrl,
                                 self.spec.barriers, filt, c.emergency_stop)
                self.run.append_run(ep.states, ep.controls, phase="collect", cycle=k, index=i,
                                    estop_step=ep.estop_step)
                tick(1)
        finally:
            system.close()

    def evaluate_cycle(self, k: int, episodes: int) -> tuple[dict[str, Any], dict[str, list[Any]]]:
        """Cycle ``k``'s policy on the system, with and without the filter; writes nothing."""
        seed_everything(self.cfg.seed, k, "eval")
        model, policy = self.load_model(k), self.load_policy(k)
        tick = self._tick(f"cycle {k}: evaluate ({episodes} starts x 2)", 2 * episodes)
        res = evaluate(self.spec, self.robot, lambda: PolicyController(policy),
                       lambda: self.make_filter(model, k, "eval"), episodes, seed_int(self.cfg.seed, k, "eval"),
                       self.cfg.emergency_stop, tick, workers=self.cfg.eval_workers)
        episodes_ = res.pop("_episodes")
        runs = list(self.run.iter_runs())
        res.update(cycle=k, system_runs=len(runs), transitions=int(sum(len(c) for _, c, _ in runs)))
        return res, episodes_

    def step_eval(self, k: int, episodes: int | None = None) -> dict[str, Any]:
        res, episodes_ = self.evaluate_cycle(k, episodes or self.cfg.eval_episodes)
        pol = [m for m in self.run.metrics() if m.get("event") == "policy" and m.get("cycle") == k]
        if pol and "predicted_success" in pol[-1]:
            res["predicted_success"] = pol[-1]["predicted_success"]
        atomic_write_text(self.run.cycle_dir(k) / "eval.json", json.dumps(res, indent=2))
        self.run.log("eval", **res)
        self._plots(k, episodes_)
        return res

    def _plots(self, k: int, episodes: dict[str, list[Any]]) -> None:
        from stlctl.evaluate import robustness_of
        from stlctl.loop.report import cycle_rows
        from stlctl.plots import plot_corrections, plot_cycles, plot_trajectories

        plot_cycles(cycle_rows(self.run), self.run.path / "plots" / "cycles.png")

        for mode, eps in episodes.items():
            states = np.stack([e.held(self.steps) for e in eps])
            ok = robustness_of(self.spec, self.robot, states) > 0
            plot_trajectories(self.spec, self.robot, states, ok, self.run.path / "plots" / f"cycle{k:03d}_{mode}.png",
                              f"cycle {k}, {'with' if mode == 'cbf' else 'without'} filter: {ok.mean():.0%} satisfied")
            if mode == "cbf":
                plot_corrections([e.filter_infos for e in eps],
                                 self.run.path / "plots" / f"cycle{k:03d}_cbf_corrections.png")

    # ------------------------------------------------------------ the loop
    def plan(self) -> list[tuple[str, int]]:
        """The steps in order. The last cycle collects nothing: no later model would use its data
        (the paper's accounting: 100 + 4 x 20 = 180 Baxter runs over 5 cycles)."""
        out = [("init", 0)]
        for k in range(1, self.cfg.cycles + 1):
            out += [("model", k), ("policy", k)] + ([("collect", k)] if k < self.cfg.cycles else []) + [("eval", k)]
        return out

    def train(self, on_eval: Callable[[dict[str, Any]], None] | None = None) -> None:
        for step, k in self.plan():
            name = f"{step}:{k}"
            if self.run.is_done(name):
                continue
            t0 = time.perf_counter()
            if step == "init":
                self.step_init()
            elif step == "model":
                self.step_model(k)
            elif step == "policy":
                self.step_policy(k)
            elif step == "collect":
                self.step_collect(k)
            else:
                res = self.step_eval(k)
                if on_eval is not None:
                    on_eval(res)
            dt = time.perf_counter() - t0
            self.timings[step] = self.timings.get(step, 0.0) + dt
            self.run.log("step", step=step, cycle=k, seconds=round(dt, 3))
            self.run.mark_done(name)


def _to(data: Transitions, device: str) -> Transitions:
    return Transitions(data.X.to(device), data.U.to(device), data.Xn.to(device))


def _finite(x: Any) -> Any:
    """NaN/inf (skipped optimiser steps) as null, so the file is strict JSON."""
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    return x
