"""Policy improvement through the learned model (paper Alg. 2).

Each iteration draws ``M`` initial states and ``M`` dropout-mask sets (one sampled model
``(f^i, g^i)`` per rollout, held over the whole horizon), rolls the policy out closed-loop::

    x_(t+1)^i = f^i(x_t^i) + g^i(x_t^i) pi(x_0^i..x_t^i; W),   t = 0..T-1,   T = spec.horizon

and takes one Adam step on ``-J(W)``, ``J = (1/M) sum_i rho_sound(phi, x_(0:T)^i)``: the sound
(Varnai-Dimarogonas) robustness is smooth and has the sign of the classical one, so ascending it
pushes rollouts towards satisfaction. Fresh samples every step make ``J`` an unbiased estimate.

Stopping: the objective is noisy (new samples every step), so the plateau rule watches its
exponential moving average ``J~_k = beta J~_(k-1) + (1 - beta) J_k`` and stops after ``patience``
steps without a new best ``J~`` (by ``min_delta``), or at ``max_iterations``. Which policy is kept
is decided separately: every ``val_every`` steps the *classical* robustness is evaluated on a
fixed validation batch (fixed x0 and fixed masks, so evaluations are comparable). Kept are the
weights with the highest mean robustness among those whose success share is within
``success_tolerance`` of the best share seen: a strict (success, mean) order would keep a policy
with one more success in 200 over one with a much larger margin (measured on the unicycle: 0.25
vs 0.34 mean robustness for 100 % vs 99.5 %), and margin is what survives model error.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np
import torch
from torch import Tensor

from stlctl.errors import UserError
from stlctl.learn.config import ImproveConfig
from stlctl.learn.policy import LSTMPolicy
from stlctl.robots.errors import DescriptorError
from stlctl.spec.robustness import compile_formula

_MAX_BAD_STEPS = 20  # consecutive non-finite objectives or gradients before giving up

X0Sampler = Callable[[int, np.random.Generator], Tensor]
"""``sampler(M, rng) -> (M, n)`` float tensor of initial states."""


class RolloutModel(Protocol):
    """What a rollout needs of a model: :class:`~stlctl.learn.model.DynamicsModel`, or a true system."""

    def sample_masks(self, batch: int, generator: torch.Generator | None = None) -> Any: ...

    def __call__(self, x: Tensor, u: Tensor, masks: Any = None) -> Tensor: ...


def rollout(policy: LSTMPolicy, model: RolloutModel, x0: Tensor, masks: Any, horizon: int) -> Tensor:
    """Closed-loop states ``(M, T+1, n)`` from ``x0 (M, n)``; ``masks`` fixed for all T steps."""
    xs = [x0]
    x, hidden, weights = x0, None, policy.step_weights()
    for _ in range(horizon):
        u, hidden = policy.step(x, hidden, weights=weights)
        x = model(x, u, masks)
        xs.append(x)
    return torch.stack(xs, 1)


def uniform_sampler(low: Any, high: Any) -> X0Sampler:
    """A sampler of initial states uniform in the box ``[low, high]`` (a descriptor's ``init``)."""
    lo, hi = np.asarray(low, dtype=np.float64), np.asarray(high, dtype=np.float64)

    def sample(M: int, rng: np.random.Generator) -> Tensor:
        return torch.as_tensor(rng.uniform(lo, hi, size=(M, lo.size)), dtype=torch.float32)

    return sample


def pool_sampler(states: Any) -> X0Sampler:
    """A sampler drawing (with replacement) from a pool of initial states ``(K, n)``.

    Use it for distributions only a System can draw (rejection sampling in the fleet): draw the
    pool once with ``system.sample_initial_state`` and keep every iteration cheap.
    """
    pool = torch.as_tensor(np.asarray(states), dtype=torch.float32)

    def sample(M: int, rng: np.random.Generator) -> Tensor:
        return pool[torch.as_tensor(rng.integers(0, pool.shape[0], size=M))]

    return sample


def _refuse_nonfinite_signals(robot: Any, states: Tensor, signals: dict[str, Tensor]) -> None:
    """Modest, finite states whose signals are not: the signal's definition is at fault, not the
    model, and no step can be taken on it, so say which signal and where (skipping would leave the
    policy as it was, with "objective nan" the only sign). States beyond 1e6 are a model that
    diverged, where a sound map may overflow float32: those steps are only skipped."""
    with torch.no_grad():
        if not bool((states.abs() <= 1e6).all()):
            return
        for name, value in signals.items():
            bad = ~torch.isfinite(value.reshape(*states.shape[:-1], -1)).all(-1)
            if bool(bad.any()):
                where = tuple(int(i) for i in bad.nonzero()[0])
                x = [round(float(v), 6) for v in states[where]]
                kind = "NaN" if bool(torch.isnan(value).any()) else "infinite"
                what = getattr(getattr(robot, "signals", {}).get(name), "source", "")
                message = (f"{what + ' ' if what else ''}is {kind} at the state {x} (step {where[-1]} of a "
                           "rollout through the learned model): a signal must be finite wherever the robot can go")
                path = getattr(robot, "path", None)
                if path is None:
                    raise UserError(f"signal {name!r} {message}")
                raise DescriptorError(path, f"signals.{name}", message)


def improve_policy(policy: LSTMPolicy, model: RolloutModel, spec: Any, robot: Any, x0_sampler: X0Sampler,
                   cfg: ImproveConfig, progress: Callable[[int, float, dict[str, float]], None] | None = None,
                   *, generator: torch.Generator | None = None,
                   rng: np.random.Generator | None = None, seed: int = 0) -> dict[str, Any]:
    """Alg. 2 on ``spec.formula``; the best policy (by validation) is loaded into ``policy``.

    ``robot`` needs ``signals_of(states (M, T+1, n)) -> {name: (M, T+1, d)}``. Randomness: masks
    from ``generator`` and initial states from ``rng`` (both seeded from ``seed`` if not
    given); same generators, same result. ``progress(iteration, objective, best)`` after every
    step, ``best`` = ``{"iteration", "robustness", "success"}`` of the kept policy.

    A step whose objective or gradient is not finite is skipped (the weights stay as they were);
    after 20 in a row the run stops with ``stopped == "non_finite"``.

    Returns ``iterations``, ``stopped`` (``"plateau"``, ``"max_iterations"``, ``"non_finite"``),
    ``best_iteration``,
    ``best_val_robustness``, ``predicted_success`` (share of the validation batch with classical
    robustness > 0 under the model, for the kept policy), ``initial_val_robustness``,
    ``initial_success``, ``objective``, ``objective_ema`` and ``grad_norm`` (per step, before
    clipping; NaN where a step was skipped), ``skipped_steps``, ``val_curve``
    (``[iteration, mean robustness, success]`` rows), ``seconds``, ``ms_per_iteration``.
    """
    gen = generator if generator is not None else torch.Generator().manual_seed(seed)
    rng = rng if rng is not None else np.random.default_rng(seed)
    ref = policy.x_mean  # initial states, masks and robustness constants follow the policy's device
    sound = compile_formula(spec.formula, "sound", nu=cfg.nu).to(ref.device)
    classical = compile_formula(spec.formula, "classical").to(ref.device)

    def draw_x0(M: int) -> Tensor:
        return x0_sampler(M, rng).to(device=ref.device, dtype=ref.dtype)

    T = spec.horizon
    model_params = [p for p in getattr(model, "parameters", list)() if p.requires_grad]
    for p in model_params:  # gradients flow *through* the model to the policy, never into it
        p.requires_grad_(False)
    try:
        x0_val = draw_x0(cfg.val_size)
        masks_val = model.sample_masks(cfg.val_size, gen)

        def validate() -> tuple[float, float]:
            with torch.no_grad():
                r = classical(robot.signals_of(rollout(policy, model, x0_val, masks_val, T)))
            return float(r.mean()), float((r > 0).float().mean())

        r0, s0 = validate()
        best, s_max = {"iteration": 0, "robustness": r0, "success": s0}, s0
        best_state = copy.deepcopy(policy.state_dict())
        val_curve = [[0, r0, s0]]
        opt = torch.optim.Adam(policy.parameters(), lr=cfg.lr)
        objective: list[float] = []
        emas: list[float] = []
        ema = best_ema = -math.inf
        since_best, stopped, it = 0, "max_iterations", 0
        grad_norms: list[float] = []
        skipped = bad_run = 0
        t0 = time.perf_counter()
        for it in range(1, cfg.max_iterations + 1):
            x0 = draw_x0(cfg.n_rollouts)
            masks = model.sample_masks(cfg.n_rollouts, gen)
            states = rollout(policy, model, x0, masks, T)
            signals = robot.signals_of(states)
            J = sound(signals).mean()
            opt.zero_grad(set_to_none=True)
            (-J).backward()
            norm = float(torch.nn.utils.clip_grad_norm_(policy.parameters(), cfg.grad_clip or math.inf))
            j = float(J.detach())
            objective.append(j)
            grad_norms.append(norm)
            if math.isfinite(j) and math.isfinite(norm):
                bad_run = 0
                opt.step()
                ema = j if ema == -math.inf else cfg.ema * ema + (1.0 - cfg.ema) * j
                if ema > best_ema + cfg.min_delta:
                    best_ema, since_best = ema, 0
                else:
                    since_best += 1
            else:  # a rollout left the model's range (inf/NaN states): skip the step, keep the weights
                _refuse_nonfinite_signals(robot, states, signals)  # ... unless the states were finite
                skipped += 1
                bad_run += 1
            emas.append(ema)
            plateau = since_best >= cfg.patience and it >= cfg.min_iterations
            give_up = bad_run >= _MAX_BAD_STEPS
            if it % cfg.val_every == 0 or it == cfg.max_iterations or plateau or give_up:
                r, s = validate()
                val_curve.append([it, r, s])
                s_max = max(s_max, s)
                kept_ok = best["success"] >= s_max - cfg.success_tolerance
                if not kept_ok or (s >= s_max - cfg.success_tolerance and r > best["robustness"]):
                    best = {"iteration": it, "robustness": r, "success": s}
                    best_state = copy.deepcopy(policy.state_dict())
            if progress is not None:
                progress(it, j, dict(best))
            if plateau or give_up:
                stopped = "plateau" if plateau else "non_finite"
                break
        seconds = time.perf_counter() - t0
        policy.load_state_dict(best_state)
    finally:
        for p in model_params:
            p.requires_grad_(True)
    return {"iterations": it, "stopped": stopped, "best_iteration": best["iteration"],
            "best_val_robustness": best["robustness"], "predicted_success": best["success"],
            "initial_val_robustness": r0, "initial_success": s0, "objective": objective,
            "objective_ema": emas, "grad_norm": grad_norms, "skipped_steps": skipped,
            "val_curve": val_curve, "seconds": seconds,
            "ms_per_iteration": 1000.0 * seconds / max(it, 1)}
