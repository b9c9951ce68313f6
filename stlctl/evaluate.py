"""Evaluation on the real (simulated) system: the paper's Table I columns.

For each of N random initial states the policy is run for the spec's horizon, once with the CBF
filter and once without. Per mode:

* **success rate**: share of runs whose classical robustness of ``task and safety`` is ``> 0``
  and that were not emergency-stopped;
* **unsafe rate**: share of runs that violated a safety conjunct (classical robustness of
  ``safety`` < 0) or were emergency-stopped;
* **mean robustness**: mean classical robustness (an e-stopped robot is held where it stopped).

Episodes are independent, so they run in worker processes (:mod:`stlctl.loop.parallel`); each
episode's randomness (filter masks, controller noise) is reseeded from ``(seed, index, mode)``, so
the numbers do not depend on how many workers ran them or in which order.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np
import torch

from stlctl.loop.collect import Controller, Episode, SafetyFilter
from stlctl.loop.parallel import EvalJob, run_episodes
from stlctl.robots.descriptor import RobotSpec
from stlctl.spec import Spec
from stlctl.spec.robustness import compile_formula


@dataclass
class ModeStats:
    success_rate: float
    unsafe_rate: float
    mean_robustness: float
    episodes: int
    estops: int
    infeasible_steps: int = 0
    mean_correction: float = 0.0
    policy_ms_median: float = 0.0
    filter_ms_median: float = 0.0
    filter_ms_p99: float = 0.0

    def as_dict(self) -> dict[str, Any]:
        return asdict(self)


def robustness_of(spec: Spec, robot: RobotSpec, states: np.ndarray, which: str = "formula") -> np.ndarray:
    """Classical robustness of ``spec.formula`` (or ``spec.safety``) on states ``(B, T+1, n)``."""
    formula = spec.formula if which == "formula" else spec.safety
    if formula is None:
        return np.full(len(states), np.inf)
    rob = compile_formula(formula, "classical")
    with torch.no_grad():
        xs = torch.as_tensor(states, dtype=torch.float64)
        return rob(robot.signals_of(xs)).numpy()


def summarise(spec: Spec, robot: RobotSpec, episodes: list[Episode]) -> tuple[ModeStats, np.ndarray]:
    steps = spec.horizon
    states = np.stack([ep.held(steps) for ep in episodes])
    rho = robustness_of(spec, robot, states)
    rho_safe = robustness_of(spec, robot, states, "safety")
    estop = np.array([ep.estopped for ep in episodes])
    success = (rho > 0) & ~estop
    unsafe = (rho_safe < 0) | estop
    infos = [i for ep in episodes for i in ep.filter_infos]
    solve = np.array([i.get("total_ms", 0.0) for i in infos]) if infos else np.zeros(1)
    pol = np.array([m for ep in episodes for m in ep.policy_ms]) if episodes else np.zeros(1)
    stats = ModeStats(
        success_rate=float(success.mean()), unsafe_rate=float(unsafe.mean()), mean_robustness=float(rho.mean()),
        episodes=len(episodes), estops=int(estop.sum()),
        infeasible_steps=int(sum(bool(i.get("infeasible")) for i in infos)),
        mean_correction=float(np.mean([i.get("correction", 0.0) for i in infos])) if infos else 0.0,
        policy_ms_median=float(np.median(pol)) if pol.size else 0.0,
        filter_ms_median=float(np.median(solve)), filter_ms_p99=float(np.percentile(solve, 99)),
    )
    return stats, rho


def evaluate(spec: Spec, robot: RobotSpec, make_controller: Callable[[], Controller],
             make_filter: Callable[[], SafetyFilter] | None, episodes: int, seed: int,
             emergency_stop: bool = True, progress: Callable[[int], None] | None = None,
             workers: int = 1) -> dict[str, Any]:
    """Run both modes from the same ``episodes`` initial states (drawn from ``seed``).

    ``workers``: processes to spread the episodes over (1 = this process, 0 = automatic; see
    :func:`stlctl.loop.parallel.worker_count`). The result is the same for every value.
    """
    system = robot.make_system()
    try:
        rng = np.random.default_rng(seed)
        x0s = [system.sample_initial_state(rng) for _ in range(episodes)]
    finally:
        system.close()
    modes = [("cbf", make_filter), ("no_cbf", None)] if make_filter is not None else [("no_cbf", None)]
    job = EvalJob(spec, robot, make_controller, modes, x0s, seed, emergency_stop)
    runs = run_episodes(job, workers, progress)
    out: dict[str, Any] = {mode: summarise(spec, robot, eps)[0].as_dict() for mode, eps in runs.items()}
    out["_episodes"] = runs
    return out
