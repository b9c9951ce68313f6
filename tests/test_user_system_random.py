"""A user's stochastic system (noise from ``np.random``, ``random``, ``torch.randn``): every run of it
gets its own seeded stream (``stlctl/robots/randomness.py``), so the same seed gives the same runs for
any number of evaluation workers, after a resumed collection and in ``stlctl.gym``, and stlctl's own
global streams are the same as without it."""

from __future__ import annotations

import itertools
import random
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from stlctl.loop.controller import SafeController
from stlctl.loop.episode import Exploration, run_episode
from stlctl.loop.evaluate import evaluate
from stlctl.robots import system as system_mod
from stlctl.robots.descriptor import load_robot
from stlctl.spec import parse_spec

_COUNTER = itertools.count()
DESCRIPTOR = """
system: "{system}"
dt: 0.1
state: [p, v]
controls:
  a: {{low: -1.0, high: 1.0}}
init: {{low: [-0.2, 0.0], high: [0.2, 0.0]}}
signals:
  p: {{state: [p]}}
"""
NOISY = """
import random
import numpy as np
import torch

class Noisy:
    def __init__(self, robot):
        self.dt = robot.dt
    def reset(self, x0):
        self.x = np.array(x0, dtype=float) + np.random.normal(0.0, 0.01, 2)
        return self.x
    def step(self, u):
        w = np.random.normal(0.0, 0.05) + random.gauss(0.0, 0.05) + float(torch.randn(()))
        self.x = self.x + self.dt * np.array([self.x[1], u[0] + w])
        return self.x
"""
CALM = """
import numpy as np

class Calm:
    def __init__(self, robot):
        self.dt = robot.dt
    def reset(self, x0):
        self.x = np.array(x0, dtype=float)
    def step(self, u):
        self.x = self.x + self.dt * np.array([self.x[1], u[0]])
        return self.x
"""
SPEC = "task = F[0, 5] (p >= 0.05)\nsafety = G[0, 5] (p <= 2)"


@pytest.fixture(autouse=True)
def _clean_registry():
    saved, mods = system_mod.systems(), set(sys.modules)
    yield
    system_mod._SYSTEMS.clear()
    system_mod._SYSTEMS.update(saved)
    for name in set(sys.modules) - mods:
        if name.startswith("userrand_"):
            del sys.modules[name]


def robot_of(tmp_path: Path, source: str, cls: str):
    mod = f"userrand_{next(_COUNTER)}"
    (tmp_path / f"{mod}.py").write_text(textwrap.dedent(source))
    path = tmp_path / f"{mod}.yaml"
    path.write_text(DESCRIPTOR.format(system=f"{mod}:{cls}"))
    return load_robot(path)


class _Push:
    last_info: dict = {}

    def reset(self) -> None: ...

    def act(self, x: np.ndarray) -> np.ndarray:
        return np.array([0.5])


def test_a_runs_noise_depends_on_its_seed_only(tmp_path: Path) -> None:
    system = robot_of(tmp_path, NOISY, "Noisy").make_system()
    np.random.seed(1)
    a = run_episode(system, np.zeros(2), 8, _Push(), seed=3).states
    np.random.seed(2), random.seed(2), torch.manual_seed(2), np.random.normal(size=5)  # other code drew before
    b = run_episode(system, np.zeros(2), 8, _Push(), seed=3).states
    c = run_episode(system, np.zeros(2), 8, _Push(), seed=4).states
    np.testing.assert_array_equal(a, b)  # a resumed collection, a worker that ran other episodes first
    assert not np.array_equal(a, c)


def test_stlctls_own_global_streams_are_untouched(tmp_path: Path) -> None:
    system = robot_of(tmp_path, NOISY, "Noisy").make_system()

    def draws() -> tuple:
        return np.random.rand(), random.random(), float(torch.rand(()))

    np.random.seed(5), random.seed(5), torch.manual_seed(5)
    expected = draws()
    np.random.seed(5), random.seed(5), torch.manual_seed(5)
    run_episode(system, np.zeros(2), 8, _Push(), seed=3)
    assert draws() == expected


def test_evaluation_of_a_stochastic_system_is_the_same_for_any_worker_count(tmp_path: Path) -> None:
    robot = robot_of(tmp_path, NOISY, "Noisy")
    spec = parse_spec(SPEC, "<spec>", robot.signal_dims(), robot.dt)

    def agent(mode: str) -> SafeController:
        return SafeController(Exploration(robot, np.random.default_rng(0), 1.0, 0.5))

    one, two = (evaluate(spec, robot, agent, 4, seed=11, workers=w) for w in (1, 2))
    for mode in one.episodes:
        for a, b in zip(one.episodes[mode], two.episodes[mode], strict=True):
            np.testing.assert_array_equal(a.states, b.states)


def test_a_deterministic_class_runs_without_the_swap(tmp_path: Path) -> None:
    calm = robot_of(tmp_path, CALM, "Calm").make_system()
    noisy = robot_of(tmp_path, NOISY, "Noisy").make_system()
    assert not type(calm).draws_random and type(noisy).draws_random
    calm.seed_run(3)
    assert calm.randomness is None


def test_gym_reset_seed_makes_a_stochastic_system_reproducible(tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    from gymnasium.utils.env_checker import check_env

    import stlctl.gym

    env = stlctl.gym.make(SPEC, robot_of(tmp_path, NOISY, "Noisy"))
    check_env(env, skip_render_check=True)  # "Deterministic step observations are not equivalent" before

    def episode(seed: int | None) -> np.ndarray:
        obs = [env.reset(seed=seed)[0]]
        np.random.normal(size=3), torch.randn(3)  # the RL library's own draws between steps
        for _ in range(env.steps):
            obs.append(env.step(np.array([0.5]))[0])
        return np.array(obs)

    a, b = episode(0), episode(0)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(episode(None)[1:] - a[:1], a[1:] - a[:1])


def test_a_second_descriptor_of_the_class_without_noise_keeps_the_swap(tmp_path: Path) -> None:
    """Two descriptors of one stochastic class, the second with its noise off: the class was marked
    deterministic by the second probe, and the first robot's runs lost their own streams."""
    source = NOISY.replace("np.random.normal(0.0, 0.01, 2)", "0.0").replace(
        "w = np.random.normal(0.0, 0.05) + random.gauss(0.0, 0.05) + float(torch.randn(()))",
        "w = np.random.normal(0.0, 0.05) if self.noisy else 0.0").replace(
        "self.dt = robot.dt", "self.dt = robot.dt\n        self.noisy = robot.params.get('noisy', True)")
    noisy = robot_of(tmp_path, source, "Noisy")
    calm = tmp_path / "calm.yaml"
    calm.write_text(noisy.path.read_text() + "params: {noisy: false}\n")
    assert type(noisy.make_system()).draws_random
    load_robot(calm)  # the same module:Class from the same folder: the same registered class, probed again
    assert type(noisy.make_system()).draws_random
