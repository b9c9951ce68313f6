"""Running the real (simulated) system: one episode of an agent from an initial state.

An episode starts at ``x0`` and applies, at each step, the control of an *agent*
(:class:`Agent`: exploration noise, or the policy through the CBF filter, see
:class:`stlctl.loop.controller.SafeController`). It ends after ``steps`` controls, or at an
emergency stop: some safety barrier required at ``t`` is ``<= 0`` on the real state (Alg. 1,
"if min(b) <= 0: break"; :meth:`stlctl.safety.BarrierRows.stops`). Every transition is kept.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from stlctl.errors import UserError
from stlctl.robots.descriptor import RobotSpec
from stlctl.robots.system import System
from stlctl.safety import BarrierRows
from stlctl.spec import Barrier

Stop = Callable[[np.ndarray, int], bool]  # (state, step) -> end the run here


class SimulationError(UserError):
    """A system returned a NaN or infinite state: its descriptor asks more than it can integrate."""


class Nominal(Protocol):
    """A nominal controller: exploration noise or the policy (``reseed`` optional)."""

    def reset(self) -> None: ...

    def __call__(self, x: np.ndarray, t: int) -> np.ndarray: ...


class Agent(Protocol):
    """What an episode runs: ``reset()`` per run, ``act(x) -> u`` per step, then ``last_info``
    (``policy_ms``, and ``filter``: the safety filter's info of that step, if it ran)."""

    last_info: dict[str, Any]

    def reset(self) -> None: ...

    def act(self, x: np.ndarray) -> np.ndarray: ...


@dataclass
class Episode:
    states: np.ndarray  # (L+1, n)
    controls: np.ndarray  # (L, m)
    estop_step: int | None = None  # t at which the emergency stop fired
    filter_infos: list[dict[str, Any]] = field(default_factory=list)
    policy_ms: list[float] = field(default_factory=list)

    @property
    def estopped(self) -> bool:
        return self.estop_step is not None

    def held(self, steps: int) -> np.ndarray:
        """States over ``steps + 1`` samples: an e-stopped robot stays where it stopped."""
        if len(self.states) >= steps + 1:
            return self.states[: steps + 1]
        pad = np.repeat(self.states[-1:], steps + 1 - len(self.states), axis=0)
        return np.concatenate([self.states, pad])


class Exploration:
    """Smooth random controls ``centre + amplitude * halfwidth * z_t``, ``z`` an AR(1) process.

    ``z_t = r z_{t-1} + sqrt(1 - r^2) e_t`` keeps unit variance for any correlation ``r``; ``e`` is
    uniform on ``[-sqrt(3), sqrt(3)]`` (unit variance) or standard normal. With ``r = 0``,
    amplitude 1 and uniform noise (after clipping, ``u ~ U(box)``) this is the paper's choice.
    The arguments are :class:`~stlctl.loop.config.ExploreConfig`'s settings, checked there.
    """

    def __init__(self, robot: RobotSpec, rng: np.random.Generator, amplitude: float = 1.0,
                 correlation: float = 0.0, distribution: str = "uniform", centre: str = "box") -> None:
        self.low, self.high = np.asarray(robot.u_low), np.asarray(robot.u_high)
        self.half = (self.high - self.low) / 2
        self.mid = (self.high + self.low) / 2 if centre == "box" else np.clip(0.0, self.low, self.high)
        self.rng, self.amp, self.r, self.dist = rng, amplitude, correlation, distribution
        self.z = np.zeros_like(self.half)

    def _noise(self) -> np.ndarray:
        if self.dist == "uniform":
            return self.rng.uniform(-np.sqrt(3.0), np.sqrt(3.0), size=self.half.shape)
        return self.rng.standard_normal(self.half.shape)

    def reseed(self, seed: int) -> None:
        """Restart the noise stream at ``seed``, so a run's controls depend on its own seed only
        (evaluation reseeds each run; data collection passes a per-run generator instead)."""
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        self.z = self._noise()

    def __call__(self, x: np.ndarray, t: int) -> np.ndarray:
        if t > 0:
            self.z = self.r * self.z + np.sqrt(1.0 - self.r ** 2) * self._noise()
        # z / sqrt(3) is in [-1, 1] for white uniform noise; correlated or Gaussian noise can leave
        # it, so clip: the amplitude is a hard bound on the excursion from the centre.
        w = np.clip(self.z / np.sqrt(3.0), -1.0, 1.0)
        return np.clip(self.mid + self.amp * self.half * w, self.low, self.high)


def emergency_stop(barriers: tuple[Barrier, ...], robot: RobotSpec, enabled: bool = True) -> Stop | None:
    """The emergency stop of a run on these barriers, or None (disabled, or no barriers)."""
    if not enabled or not barriers:
        return None
    return BarrierRows(barriers, robot).stops


def run_episode(system: System, x0: np.ndarray, steps: int, agent: Agent, stop: Stop | None = None,
                seed: int | None = None) -> Episode:
    """One run of the system from ``x0`` for ``steps`` controls (fewer on an emergency stop); ``seed``
    seeds the system's own randomness for the run (:meth:`System.seed_run`)."""
    if seed is not None:
        system.seed_run(seed)
    x = system.reset(np.asarray(x0, dtype=np.float64))
    check_finite_state(system, x, x0, 0, None)
    agent.reset()
    states, controls = [x], []
    ep = Episode(np.empty(0), np.empty(0))
    for t in range(steps):
        if stop is not None and stop(x, t):
            ep.estop_step = t
            break
        u = agent.act(x)
        info = agent.last_info
        ep.policy_ms.append(info.get("policy_ms", 0.0))
        if "filter" in info:
            ep.filter_infos.append(info["filter"])
        u = system.clip(u)
        x = system.step(u)
        check_finite_state(system, x, x0, t + 1, u)
        states.append(x)
        controls.append(u)
    else:
        if stop is not None and stop(x, steps):  # the last state counts too
            ep.estop_step = steps
    ep.states = np.asarray(states)
    ep.controls = np.asarray(controls).reshape(len(controls), system.robot.n_control)
    return ep


def check_finite_state(system: System, x: np.ndarray, x0: np.ndarray, t: int, u: np.ndarray | None) -> None:
    """A state with NaN or inf ends the command naming the robot: the simulation diverged (a huge dt,
    control box or initial speed). Kept, it was blamed on the run's data file ("remove the file and
    resume", which diverges again) or on the model's transitions."""
    if np.all(np.isfinite(x)):
        return
    robot = system.robot
    fmt = dict(precision=4, threshold=12, max_line_width=10_000)
    after = f"at step {t} (after the control {np.array2string(np.asarray(u), **fmt)})" if u is not None else "at reset"
    raise SimulationError(
        f"{robot.path}: robot {robot.name}: the simulation reached a non-finite state "
        f"{np.array2string(np.asarray(x), **fmt)} {after}, in a run from {np.array2string(np.asarray(x0), **fmt)}; "
        "the descriptor's dt, substeps, controls or init are too large for it to integrate")
