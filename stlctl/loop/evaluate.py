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

The results are typed (:class:`ModeStats` per mode, :class:`CycleEval` per cycle); their
``as_dict`` is the JSON that ``eval.json`` and ``metrics.jsonl`` hold, and ``from_dict`` reads it
back (also from runs written before a field existed).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from stlctl.loop.episode import Agent, Episode
from stlctl.loop.parallel import EvalJob, run_episodes
from stlctl.loop.seeds import evaluation_starts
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

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ModeStats:
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in d.items() if k in names})


MODES = ("cbf", "no_cbf")


@dataclass
class CycleEval:
    """One cycle's evaluation as recorded in ``eval.json`` (``cbf`` / ``no_cbf`` are the modes)."""

    cycle: int
    modes: dict[str, ModeStats]
    system_runs: int
    transitions: int
    predicted_success: float | None = None  # under the model, from the policy step

    def as_dict(self) -> dict[str, Any]:
        out: dict[str, Any] = {m: s.as_dict() for m, s in self.modes.items()}
        out.update(cycle=self.cycle, system_runs=self.system_runs, transitions=self.transitions)
        if self.predicted_success is not None:
            out["predicted_success"] = self.predicted_success
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> CycleEval:
        return cls(int(d["cycle"]), {m: ModeStats.from_dict(d[m]) for m in MODES if m in d},
                   int(d.get("system_runs", 0)), int(d.get("transitions", 0)), d.get("predicted_success"))


@dataclass
class Evaluation:
    """What :func:`evaluate` returns: statistics and the episodes themselves, per mode."""

    stats: dict[str, ModeStats]
    episodes: dict[str, list[Episode]] = field(default_factory=dict)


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


def evaluate(spec: Spec, robot: RobotSpec, make_agent: Callable[[str], Agent], episodes: int, seed: int,
             modes: Sequence[str] = MODES, emergency_stop: bool = True,
             progress: Callable[[int], None] | None = None, workers: int = 1) -> Evaluation:
    """Run every mode from the same ``episodes`` initial states (drawn from ``seed``);
    ``make_agent(mode)`` builds the agent of a mode (``cbf``: through the filter, ``no_cbf``: without).

    ``workers``: processes to spread the episodes over (1 = this process, 0 = automatic; see
    :func:`stlctl.loop.parallel.worker_count`). The result is the same for every value.
    """
    system = robot.make_system()
    try:
        rng = evaluation_starts(seed)
        x0s = [system.sample_initial_state(rng) for _ in range(episodes)]
    finally:
        system.close()
    job = EvalJob(spec, robot, make_agent, list(modes), x0s, seed, emergency_stop)
    runs = run_episodes(job, workers, progress)
    return Evaluation({mode: summarise(spec, robot, eps)[0] for mode, eps in runs.items()}, runs)
