"""Settings of the whole learning loop, resolved from defaults < descriptor ``train:`` < options.

Defaults are the paper's Baxter column (Table/Sec. V); a robot descriptor's ``train:`` section
overrides them per robot (``train: {n_init_runs: 50, cbf: {alpha: 0.5}}``), and command-line
options (``--set key=value``) override both. The resolved result is what ``config.yaml`` records.
The mechanism (types, checks, listing) is :mod:`stlctl.settings`; this module only declares.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from stlctl.learn.config import ImproveConfig, ModelConfig, PolicyConfig
from stlctl.safety.config import CBFConfig
from stlctl.settings import apply, at_least, between, one_of, section, setting, to_plain, validate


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

    amplitude: float = setting(1.0, "exploration amplitude as a fraction of each control's half range",
                               between(0.0, 1.0, open_lo=True))
    correlation: float = setting(0.0, "step-to-step correlation of the exploration noise (0 = white)",
                                 between(0.0, 1.0, open_hi=True))
    distribution: str = setting("uniform", "noise distribution: uniform (paper) or gaussian (clipped to the box)",
                                one_of("uniform", "gaussian"))
    centre: str = setting("box", "centre of exploration: box (middle of the control box) or zero (clipped)",
                          one_of("box", "zero"))
    target_survival: float = setting(0.0, "adapt the amplitude run by run so that this share of runs ends "
                                          "without an emergency stop (0 = keep the amplitude fixed)",
                                     between(0.0, 1.0))
    min_amplitude: float = setting(0.02, "lower bound of the adapted amplitude", between(0.0, 1.0, open_lo=True))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class TrainConfig:
    """One training run: data collection, model, policy, filter, cycles, evaluation."""

    seed: int = setting(0, "seed of everything (initial states, exploration, shuffles, masks, policy init)",
                         at_least(0))
    cycles: int = setting(5, "cycles of model -> policy -> collect -> evaluate; paper: 5 (Baxter), 4 (fleet)",
                          at_least(1))
    n_init_runs: int = setting(100, "N_0: random-control runs for the first data set; paper: 100 (Baxter)",
                               at_least(1))
    init_steps: int = setting(0, "T_0: steps per random run (0 = the spec's horizon)", at_least(0))
    run_steps: int = setting(0, "the longest run the robot's task allows, in steps (0 = no limit): a spec "
                                "whose horizon is longer is refused when the run is set up", at_least(0))
    runs_per_cycle: int = setting(20, "N_s: runs collected per cycle with policy + filter; paper: 20", at_least(1))
    eval_episodes: int = setting(100, "random initial states for evaluation after each cycle; paper: 100",
                                 at_least(1))
    eval_workers: int = setting(0, "processes for evaluation episodes (0 = min(episodes, usable CPUs, 4); 1 = in "
                                   "this process); results do not depend on it: each episode is reseeded from "
                                   "(seed, index, mode)", at_least(0))
    eval_overlap: bool = setting(True, "evaluate cycle k in a background process (one episode worker) while "
                                 "cycle k + 1 trains, on a CPU run with 2+ cores; the last cycle's evaluation "
                                 "runs in the foreground; results are the same either way")
    emergency_stop: bool = setting(True, "end a run when any active safety barrier is <= 0 on the real state")
    device: str = setting("cpu", "torch device for model and policy training: cpu or cuda", one_of("cpu", "cuda"))
    explore: ExploreConfig = section(ExploreConfig, "first-data exploration")
    model: ModelConfig = section(ModelConfig, "dynamics model")
    policy: PolicyConfig = section(PolicyConfig, "LSTM policy")
    improve: ImproveConfig = section(ImproveConfig, "policy improvement")
    cbf: CBFConfig = section(CBFConfig, "CBF safety filter")

    def __post_init__(self) -> None:
        # Every setting is checked here, not at first use: a bad value must not cost a cycle of training.
        validate(self)


def resolve(overrides: dict[str, Any] | None, where: str = "train", base: TrainConfig | None = None) -> TrainConfig:
    """Apply a nested override mapping (a descriptor's ``train:`` section, or options)."""
    return apply(base or TrainConfig(), overrides, where)


def to_dict(cfg: TrainConfig) -> dict[str, Any]:
    """The nested mapping ``config.yaml`` records."""
    return to_plain(cfg)


def from_dict(d: dict[str, Any], where: str = "config.yaml: train") -> TrainConfig:
    """Inverse of :func:`to_dict`, for reloading ``config.yaml``; keys since removed are skipped."""
    return apply(TrainConfig(), d, where, stored=True)
