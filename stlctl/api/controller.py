"""The public controller API: a trained run's policy and safety filter as one object.

A thin wrapper over the loop's :class:`~stlctl.loop.controller.SafeController` (the very object
data collection and evaluation run), with the run's robot and spec at hand:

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

from numbers import Integral
from pathlib import Path
from typing import Any

import numpy as np

from stlctl.api.signal_input import ArgumentTypeError, SignalShapeError, flag

__all__ = ["Controller", "load_robot"]


def load_robot(name_or_path: str | Path) -> Any:
    """A robot descriptor by name (./robots, $STLCTL_ROBOTS, packaged) or path -> ``RobotSpec``."""
    from stlctl.robots.descriptor import load_robot as _load

    if not isinstance(name_or_path, str | Path):
        raise ArgumentTypeError(f"load_robot: expected a name or a path, got {type(name_or_path).__name__}")
    return _load(name_or_path)


class Controller:
    """``reset()``, ``act(x) -> u`` (policy then filter), ``act(x, filter=False)``, ``last_info``.

    ``last_info``: ``t``, ``u_nom`` (the policy's control), ``u`` (the one returned), ``filtered``,
    ``modified`` (the filter changed the control), ``policy_ms`` and, when the filter ran, ``filter``
    (its diagnostics: active rows, barrier values, margins, slack, solver status and times).
    """

    def __init__(self, inner: Any, robot: Any, spec: Any, cycle: int, run_dir: Path | None = None) -> None:
        self.inner, self.robot, self.spec, self.cycle, self.run_dir = inner, robot, spec, cycle, run_dir

    @classmethod
    def load(cls, run_dir: str | Path, cycle: int | None = None) -> Controller:
        """Cycle ``cycle``'s policy and filter of a run (default: the last trained cycle)."""
        from stlctl.loop.context import RunContext
        from stlctl.loop.controller import SafeController

        if not isinstance(run_dir, str | Path):
            raise ArgumentTypeError(f"Controller.load: run_dir must be a str or Path, got {type(run_dir).__name__}")
        if cycle is not None and (not isinstance(cycle, Integral) or isinstance(cycle, bool)):
            raise ArgumentTypeError(f"Controller.load: cycle must be an int or None, got {cycle!r}")
        ctx = RunContext.open(Path(run_dir))
        k = ctx.trained_cycle(cycle)
        inner = SafeController.for_cycle(ctx, k, filtered=bool(ctx.spec.barriers))
        return cls(inner, ctx.robot, ctx.spec, k, Path(run_dir))

    @property
    def n_state(self) -> int:
        return int(self.robot.n_state)

    @property
    def n_control(self) -> int:
        return int(self.robot.n_control)

    @property
    def filter(self) -> Any:
        """The CBF filter (None when the spec has no safety part)."""
        return self.inner.filter

    @property
    def policy_step(self) -> Any:
        """The policy's numpy single-step form (:class:`~stlctl.learn.policy.FastPolicy`)."""
        return self.inner.nominal.fast

    @property
    def t(self) -> int:
        return self.inner.t

    @property
    def last_info(self) -> dict[str, Any]:
        return self.inner.last_info

    def reset(self, seed: int = 0) -> None:
        """Start a new run: zero the policy's memory, ``t = 0``, restart the filter's random masks."""
        if not isinstance(seed, Integral) or isinstance(seed, bool) or seed < 0:
            raise ArgumentTypeError(f"reset: seed must be an int >= 0, got {seed!r}")
        self.inner.reset(int(seed))

    def act(self, x: Any, filter: bool = True) -> np.ndarray:  # noqa: A002 - the documented keyword
        """The control for state ``x (n,)`` at the current step; then ``t`` advances."""
        filter = flag("act: filter", filter)  # noqa: A001 - filter=None must not mean "no safety filter"
        if hasattr(x, "detach"):  # a torch tensor, perhaps one that requires grad
            x = x.detach().cpu().numpy()
        try:
            x = np.asarray(x if x is not None else "", dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise SignalShapeError(f"act: expected a state of {self.n_state} numbers, got {x!r:.80}") from None
        if x.shape != (self.n_state,) or not np.isfinite(x).all():
            raise SignalShapeError(f"act: expected a finite state of {self.n_state} numbers, got {x.tolist()}")
        u = np.asarray(self.inner.act(x, filter=filter), dtype=np.float64)
        info = self.inner.last_info
        info["modified"] = bool(info.get("filter", {}).get("modified", False))
        return u
