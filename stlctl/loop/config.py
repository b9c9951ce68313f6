"""Settings of the whole learning loop, resolved from defaults < descriptor ``train:`` < options.

Defaults are the paper's Baxter column (Table/Sec. V); a robot descriptor's ``train:`` section
overrides them per robot (``train: {n_init_runs: 50, cbf: {alpha: 0.5}}``), and command-line
options override both. The resolved result is what ``config.yaml`` records.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from stlctl.learn.config import ImproveConfig, ModelConfig, PolicyConfig, _f, with_overrides
from stlctl.safety.config import CBFConfig


@dataclass(frozen=True)
class ExploreConfig:
    """Controls of the first, model-free runs (Alg. 1 before any model exists).

    The paper draws ``u ~ Uniform(U)`` independently each step. On a torque-controlled arm that
    flails through the whole reach and breaks a safety term within about a second, so the data
    never covers the states the task visits. Here exploration is a smooth random process around
    the box centre: ``u_t = centre + amplitude * halfwidth * z_t`` with ``z`` an AR(1) process of
    unit variance and correlation ``correlation`` between steps; ``amplitude = 1, correlation =
    0`` with ``distribution = uniform`` is the paper's choice. The emergency stop ends a run when a
    safety barrier reaches zero, as in Alg. 1.

    With ``target_survival > 0`` the amplitude adapts from run to run (a Robbins-Monro step on its
    logarithm: ``log a += 0.5 (survived - target)``), so the first data set is as wide as the robot
    allows without every run ending in an emergency stop, whatever the robot.
    """

    amplitude: float = _f(1.0, "exploration amplitude as a fraction of each control's half range")
    correlation: float = _f(0.0, "step-to-step correlation of the exploration noise (0 = white)")
    distribution: str = _f("uniform", "noise distribution: uniform (paper) or gaussian (clipped to the box)")
    centre: str = _f("box", "centre of exploration: box (middle of the control box) or zero (clipped)")
    target_survival: float = _f(0.0, "adapt the amplitude run by run so that this share of runs ends without an "
                                     "emergency stop (0 = keep the amplitude fixed)")
    min_amplitude: float = _f(0.02, "lower bound of the adapted amplitude")


@dataclass(frozen=True)
class TrainConfig:
    """One training run: data collection, model, policy, filter, cycles, evaluation."""

    seed: int = _f(0, "seed of everything (initial states, exploration, shuffles, masks, policy init)")
    cycles: int = _f(5, "cycles of model -> policy -> collect -> evaluate; paper: 5 (Baxter), 4 (fleet)")
    n_init_runs: int = _f(100, "N_0: random-control runs for the first data set; paper: 100 (Baxter)")
    init_steps: int = _f(0, "T_0: steps per random run (0 = the spec's horizon)")
    runs_per_cycle: int = _f(20, "N_s: runs collected per cycle with policy + filter; paper: 20")
    eval_episodes: int = _f(100, "random initial states for evaluation after each cycle; paper: 100")
    eval_workers: int = _f(0, "processes for evaluation episodes (0 = min(episodes, usable CPUs, 4); 1 = in "
                              "this process); results do not depend on it: each episode is reseeded from "
                              "(seed, index, mode)")
    emergency_stop: bool = _f(True, "end a run when any active safety barrier is <= 0 on the real state")
    device: str = _f("cpu", "torch device for model and policy training: cpu or cuda")
    explore: ExploreConfig = field(default_factory=ExploreConfig, metadata={"help": "first-data exploration"})
    model: ModelConfig = field(default_factory=ModelConfig, metadata={"help": "dynamics model"})
    policy: PolicyConfig = field(default_factory=PolicyConfig, metadata={"help": "LSTM policy"})
    improve: ImproveConfig = field(default_factory=ImproveConfig, metadata={"help": "policy improvement"})
    cbf: CBFConfig = field(default_factory=CBFConfig, metadata={"help": "CBF safety filter"})

    def __post_init__(self) -> None:
        # Checked here, not at the first evaluation: a bad value must not cost a cycle of training.
        if self.eval_workers < 0:
            raise ValueError(f"eval_workers: must be >= 0 (0 = automatic), got {self.eval_workers}")


NESTED = {"explore": ExploreConfig, "model": ModelConfig, "policy": PolicyConfig, "improve": ImproveConfig,
          "cbf": CBFConfig}


def resolve(overrides: dict[str, Any] | None, where: str = "train", base: TrainConfig | None = None) -> TrainConfig:
    """Apply a nested override mapping (a descriptor's ``train:`` section, or options)."""
    cfg = base or TrainConfig()
    if not overrides:
        return cfg
    flat = {k: v for k, v in overrides.items() if k not in NESTED and k != "run_steps"}
    nested = {k: v for k, v in overrides.items() if k in NESTED}
    cfg = with_overrides(cfg, flat, where)
    for key, sub in nested.items():
        if not isinstance(sub, dict):
            raise ValueError(f"{where}.{key}: expected a mapping of settings")
        cfg = dataclasses.replace(cfg, **{key: with_overrides(getattr(cfg, key), sub, f"{where}.{key}")})
    return cfg


def to_dict(cfg: TrainConfig) -> dict[str, Any]:
    def conv(x: Any) -> Any:
        if isinstance(x, tuple):
            return [conv(v) for v in x]
        return x

    d = dataclasses.asdict(cfg)
    return {k: ({kk: conv(vv) for kk, vv in v.items()} if isinstance(v, dict) else conv(v)) for k, v in d.items()}


def from_dict(d: dict[str, Any]) -> TrainConfig:
    """Inverse of :func:`to_dict` (for reloading ``config.yaml``)."""
    known = {f.name for f in dataclasses.fields(TrainConfig)}
    return resolve({k: v for k, v in d.items() if k in known})
