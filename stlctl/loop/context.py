"""What every step of a run works with: the run directory, its spec, robot and settings, its seeds.

A :class:`RunContext` is built once per command (``RunContext.open(path)`` reads a run
directory's own copies of the spec, descriptor and settings) and handed to the step functions
(:mod:`stlctl.loop.steps`) and the scheduler (:mod:`stlctl.loop.plan`). It holds no data: each
step reads the data it needs once (:class:`stlctl.loop.rundata.RunData`).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

from stlctl.errors import UserError
from stlctl.learn import checkpoint
from stlctl.learn.dynamics import DynamicsModel
from stlctl.learn.policy import LSTMPolicy
from stlctl.loop.config import TrainConfig, from_dict
from stlctl.loop.seeds import Seeds
from stlctl.robots.descriptor import RobotSpec, load_robot
from stlctl.runs import RunDir, RunDirError
from stlctl.spec import Spec, load_spec

TRAIN_SECTIONS = ("seed", "cycles", "explore", "model", "policy", "improve", "cbf")  # in every run's config.yaml


class Progress(Protocol):
    """Where long steps report progress (the CLI draws rich bars; tests pass nothing)."""

    def task(self, label: str, total: int | None) -> Callable[..., None]:
        """``advance(n=1, status=None)``: ``n`` more done; ``status`` the step's latest numbers."""


class NoCycleError(UserError):
    """A cycle was asked for that has no trained model and policy (yet)."""


@dataclass
class RunContext:
    run: RunDir
    spec: Spec
    robot: RobotSpec
    cfg: TrainConfig
    progress: Progress | None = None
    timings: dict[str, float] = field(default_factory=dict)  # wall seconds per step kind, this session

    @classmethod
    def open(cls, path: Path, progress: Progress | None = None) -> RunContext:
        """A run directory with the spec, descriptor and settings it was created with."""
        run = RunDir.open(path)
        robot = load_robot(run.path / "robot.yaml")
        train = run.config().get("train")
        missing = [k for k in TRAIN_SECTIONS if not isinstance(train, dict) or k not in train]
        if missing:  # every run records all its settings: resuming on defaults would change the run quietly
            raise RunDirError(f"{run.path / 'config.yaml'} is damaged: its train: section lacks {', '.join(missing)}; "
                              "restore the file from a copy")
        cfg = from_dict(train, f"{run.path / 'config.yaml'}: train")
        spec = load_spec(run.path / "spec.stl", robot, max_steps=cfg.run_steps or None)
        return cls(run, spec, robot, cfg, progress)

    @property
    def seeds(self) -> Seeds:
        return Seeds(self.cfg.seed)

    @property
    def steps(self) -> int:
        """Controls per run: the spec's horizon."""
        return self.spec.horizon

    def tick(self, label: str, total: int | None = None) -> Callable[..., None]:
        if self.progress is None:
            return lambda n=1, status=None: None
        return self.progress.task(label, total)

    # ------------------------------------------------------------ networks
    def new_model(self) -> DynamicsModel:
        m = self.cfg.model
        return DynamicsModel(self.robot.n_state, self.robot.n_control, m.hidden, m.dropout, self.robot.sincos_pairs)

    def new_policy(self) -> LSTMPolicy:
        p = self.cfg.policy
        return LSTMPolicy(self.robot.n_state, self.robot.n_control, self.robot.u_low, self.robot.u_high,
                          p.layers, p.width, p.head_gain)

    def load_model(self, k: int) -> DynamicsModel:
        return checkpoint.load_model(self.run.cycle(k).model).eval()

    def load_policy(self, k: int) -> LSTMPolicy:
        return checkpoint.load_policy(self.run.cycle(k).policy).eval()

    def trained_cycle(self, cycle: int | None = None) -> int:
        """``cycle`` if it has a model and a policy, or (None) the last cycle that has both."""
        done = self.run.trained_cycles()
        if not done:
            raise NoCycleError(f"{self.run.path} has no trained policy yet: continue its training with "
                              f"'stlctl train --resume {self.run.path}' (or its steps, train-model then train-policy)")
        k = done[-1] if cycle is None else int(cycle)
        if k not in done:
            raise NoCycleError(f"cycle {k} has no policy; cycles with one: {', '.join(map(str, done))}")
        return k
