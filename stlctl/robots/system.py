"""The contract between stlctl and a simulated robot.

A :class:`System` is a physics simulation the learner can only *observe*: it is reset to a
state, given a control, and reports the next state. It never exposes its equations. Concrete
systems (URDF arms in PyBullet, Create 2 fleet, ...) register themselves under a name that robot
descriptors (``robots/*.yaml``) refer to with ``system: NAME``.

Signal maps are the other half of the contract: differentiable torch functions from a batch of
states ``(..., n)`` to a signal ``(..., d)`` (for example an arm's forward kinematics). They are
registered by name so a descriptor can say ``h: {map: fleet_heading, robot: 1}``. They must be pure
torch so gradients flow from STL robustness back to the policy.
"""

from __future__ import annotations

import os
import sys
from abc import ABC, abstractmethod
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

SignalFn = Callable[[torch.Tensor], torch.Tensor]


class System(ABC):
    """A simulated robot stepping at a fixed control period ``dt``.

    Subclasses are constructed as ``cls(robot)`` where ``robot`` is the validated
    :class:`~stlctl.robots.descriptor.RobotSpec` (dt, substeps, control box, scene, params).
    """

    def __init__(self, robot: Any) -> None:
        self.robot = robot
        self.dt: float = robot.dt
        self.u_low = np.asarray(robot.u_low, dtype=np.float64)
        self.u_high = np.asarray(robot.u_high, dtype=np.float64)

    @abstractmethod
    def reset(self, x0: np.ndarray) -> np.ndarray:
        """Put the simulation in state ``x0`` (shape ``(n,)``) and return the observed state."""

    @abstractmethod
    def step(self, u: np.ndarray) -> np.ndarray:
        """Apply control ``u`` (clipped to the box) for one period ``dt``; return the next state."""

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """Draw an initial state from the descriptor's ``init`` distribution."""
        return sample_init(self.robot.init, rng)

    def render(self, path: Path, regions: list[Any] | None = None, width: int = 960,
               height: int = 720) -> Path:
        """Write a PNG of the scene (optionally with spec regions drawn) to ``path``."""
        raise NotImplementedError(f"system {type(self).__name__} cannot render")

    def close(self) -> None:  # noqa: B027 - optional hook
        """Release simulator resources."""

    def seed_run(self, seed: int) -> None:  # noqa: B027 - optional hook
        """Seed the system's own randomness for the run that starts next (a user's stochastic class:
        :mod:`stlctl.robots.randomness`); the built-in systems are deterministic and ignore it."""

    def clip(self, u: np.ndarray) -> np.ndarray:
        return np.clip(np.asarray(u, dtype=np.float64), self.u_low, self.u_high)


def steps_per_second(robot: Any, n: int = 60, seed: int = 0) -> float:
    """Control steps per second of wall time under uniform random controls (``robot``: spec or system)."""
    import time

    system = robot if isinstance(robot, System) else robot.make_system()
    rng = np.random.default_rng(seed)
    try:
        system.reset(system.sample_initial_state(rng))
        us = rng.uniform(system.u_low, system.u_high, size=(n, len(system.u_low)))
        start = time.perf_counter()
        for u in us:
            system.step(u)
        return n / (time.perf_counter() - start)
    finally:
        if system is not robot:
            system.close()


def sample_init(init: dict[str, Any], rng: np.random.Generator) -> np.ndarray:
    """Uniform initial-state distribution: ``{low: [...], high: [...]}``."""
    low = np.asarray(init["low"], dtype=np.float64)
    high = np.asarray(init["high"], dtype=np.float64)
    return rng.uniform(low, high)


@dataclass(frozen=True)
class SignalMap:
    """A registered output map ``states (..., n) -> signal (..., dim)``; ``dim`` may depend on params."""

    name: str
    make: Callable[..., tuple[int, SignalFn]]  # make(ctx: signals.MapContext, **map_args) -> (dim, fn)
    doc: str


_SYSTEMS: dict[str, type[System]] = {}
_SIGNAL_MAPS: dict[str, SignalMap] = {}


def register_system(name: str) -> Callable[[type[System]], type[System]]:
    def deco(cls: type[System]) -> type[System]:
        _SYSTEMS[name] = cls
        return cls

    return deco


def register_signal_map(name: str, doc: str = "") -> Callable[[Callable[..., tuple[int, SignalFn]]],
                                                              Callable[..., tuple[int, SignalFn]]]:
    def deco(make: Callable[..., tuple[int, SignalFn]]) -> Callable[..., tuple[int, SignalFn]]:
        _SIGNAL_MAPS[name] = SignalMap(name, make, doc or (make.__doc__ or "").strip())
        return make

    return deco


def _load_builtin() -> None:
    # Importing the modules registers their systems and maps; optional ones may be absent.
    import importlib

    for mod in ("stlctl.robots.point_mass", "stlctl.robots.fleet", "stlctl.robots.urdf_arm"):
        try:
            with quiet_stdout():
                importlib.import_module(mod)
        except ModuleNotFoundError as exc:  # a module not written yet must not break the others
            if exc.name != mod:
                raise


def systems() -> dict[str, type[System]]:
    _load_builtin()
    return dict(_SYSTEMS)


def signal_maps() -> dict[str, SignalMap]:
    _load_builtin()
    return dict(_SIGNAL_MAPS)


@contextmanager
def quiet_stdout(fds: tuple[int, ...] = (1, 2), sink: int | None = None) -> Iterator[None]:
    """Keep C-level writes to these file descriptors off the terminal (PyBullet prints its build
    time on import and ``argv[0]=`` on connect; Python-level redirection cannot catch them), into
    the file descriptor ``sink`` if given, else nowhere.
    Python exceptions still propagate and are printed after the descriptors are restored."""
    sys.stdout.flush()
    sys.stderr.flush()
    try:
        saved = [os.dup(fd) for fd in fds]
    except OSError:  # no real descriptors (some embedded runners): nothing to silence
        yield
        return
    devnull = os.open(os.devnull, os.O_WRONLY) if sink is None else os.dup(sink)
    try:
        for fd in fds:
            os.dup2(devnull, fd)
        yield
    finally:
        for fd, old in zip(fds, saved, strict=True):
            os.dup2(old, fd)
            os.close(old)
        os.close(devnull)


def direct_client():  # noqa: ANN201 - pybullet_utils.bullet_client.BulletClient
    """A PyBullet DIRECT client (its own physics server), started quietly."""
    with quiet_stdout():
        import pybullet as pb
        from pybullet_utils import bullet_client

        return bullet_client.BulletClient(connection_mode=pb.DIRECT)
