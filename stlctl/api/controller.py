"""The public controller API: a trained run's policy and safety filter as one object.

>>> ctrl = Controller.load("runs/my_run")          # doctest: +SKIP
>>> ctrl.reset()                                    # doctest: +SKIP
>>> u = ctrl.act(x)             # policy, then the CBF filter   # doctest: +SKIP
>>> u_raw = ctrl.act(x, filter=False)               # doctest: +SKIP
>>> ctrl.last_info["modified"]                      # doctest: +SKIP

``act`` advances the policy's memory (its LSTM state) and the step counter ``t`` whether or not
the filter runs; ``reset`` starts a new run. The filter at step ``t`` enforces the safety rows
active at ``t + 1`` (the spec's windows count from the reset).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["Controller", "load_robot"]


def load_robot(name_or_path: str | Path) -> Any:
    """A robot descriptor by name (./robots, $STLCTL_ROBOTS, packaged) or path -> ``RobotSpec``."""
    from stlctl.robots.descriptor import load_robot as _load

    return _load(name_or_path)


class Controller:
    """``reset()``, ``act(x) -> u`` (policy then filter), ``act(x, filter=False)``, ``last_info``."""

    def __init__(self, policy: Any, safety_filter: Any, robot: Any, spec: Any, cycle: int,
                 run_dir: Path | None = None) -> None:
        from stlctl.learn.policy import FastPolicy

        self.policy, self.filter, self.robot, self.spec = policy, safety_filter, robot, spec
        self.cycle, self.run_dir = cycle, run_dir
        self._fast = FastPolicy(policy)
        self.t = 0
        self.last_info: dict[str, Any] = {}

    @classmethod
    def load(cls, run_dir: str | Path, cycle: int | None = None) -> Controller:
        """Cycle ``cycle``'s policy and filter of a run (default: the last cycle with a policy)."""
        trainer, k = _trainer(Path(run_dir), cycle)
        model = trainer.load_model(k)
        filt = trainer.make_filter(model, k, "eval") if trainer.spec.barriers else None
        return cls(trainer.load_policy(k), filt, trainer.robot, trainer.spec, k, Path(run_dir))

    @property
    def n_state(self) -> int:
        return int(self.robot.n_state)

    @property
    def n_control(self) -> int:
        return int(self.robot.n_control)

    def reset(self, seed: int = 0) -> None:
        """Start a new run: zero the policy's memory, ``t = 0``, restart the filter's random masks."""
        self._fast.reset()
        self.t = 0
        self.last_info = {}
        if self.filter is not None:
            self.filter.reseed(seed)

    def act(self, x: Any, filter: bool = True) -> np.ndarray:  # noqa: A002 - the documented keyword
        """The control for state ``x (n,)`` at the current step; then ``t`` advances."""
        x = np.asarray(x, dtype=np.float64).reshape(-1)
        if x.shape != (self.n_state,):
            from stlctl.errors import UserError

            raise UserError(f"act: expected a state of {self.n_state} numbers, got shape {x.shape}")
        u_nom = np.asarray(self._fast(x), dtype=np.float64)
        info: dict[str, Any] = {"t": self.t, "u_nom": u_nom, "filtered": False, "modified": False}
        u = u_nom
        if filter and self.filter is not None:
            u, finfo = self.filter.certify(x, u_nom, self.t)
            u = np.asarray(u, dtype=np.float64)
            info.update(finfo, filtered=True)
        info["u"] = u
        self.last_info = info
        self.t += 1
        return u


def _trainer(run_dir: Path, cycle: int | None) -> tuple[Any, int]:
    """The loop's view of a run directory and the cycle to use."""
    from stlctl.errors import UserError
    from stlctl.loop.config import from_dict
    from stlctl.loop.cycles import Trainer
    from stlctl.robots.descriptor import load_robot as _load
    from stlctl.runs import RunDir
    from stlctl.spec import load_spec

    run = RunDir.open(run_dir)
    robot = _load(run.path / "robot.yaml")
    spec = load_spec(run.path / "spec.stl", robot)
    trainer = Trainer(run, spec, robot, from_dict(run.config().get("train", {})), log=lambda _m: None)
    done = sorted(int(p.parent.name) for p in (run.path / "cycles").glob("*/policy.pt"))
    if not done:
        raise UserError(f"{run.path}: no cycle has a trained policy yet")
    k = done[-1] if cycle is None else int(cycle)
    if k not in done:
        raise UserError(f"{run.path}: cycle {k} has no policy (cycles with one: {', '.join(map(str, done))})")
    if not (run.cycle_dir(k) / "model.pt").exists():
        raise UserError(f"{run.path}: cycle {k} has no model.pt")
    return trainer, k
