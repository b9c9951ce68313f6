"""Policy improvement (Alg. 2) on the point-mass reach-avoid task."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from torch import nn

from stlctl.learn import DynamicsModel, FastPolicy, ImproveConfig, LSTMPolicy, improve_policy, uniform_sampler
from stlctl.robots.descriptor import load_robot
from stlctl.robots.point_mass import transition_matrices
from stlctl.spec import parse_spec
from stlctl.spec.robustness import compile_formula

torch.set_num_threads(1)

# Reach the goal disc east of a disc obstacle and stay 3 steps (0.75 s); never touch the obstacle.
SPEC = """
region goal = ball([1.2, 0.0], 0.3)
region obs = ball([0.0, 0.0], 0.4)
task = F[0, 16] G[0, 3] (p in goal)
safety = G[0, 19] (p not in obs)
"""


@pytest.fixture(scope="module")
def robot():
    return load_robot("point_mass")


@pytest.fixture(scope="module")
def spec(robot):
    return parse_spec(SPEC, signals=robot.signal_dims())


class TrueDynamics(nn.Module):
    """The point mass's exact ``x' = A x + B u`` behind the model interface (no masks, no noise)."""

    def __init__(self, dt: float) -> None:
        super().__init__()
        a, b = transition_matrices(dt)
        self.register_buffer("A", torch.tensor(a, dtype=torch.float32))
        self.register_buffer("B", torch.tensor(b, dtype=torch.float32))

    def sample_masks(self, batch: int, generator: torch.Generator | None = None) -> None:
        return None

    def forward(self, x: torch.Tensor, u: torch.Tensor, masks: None = None) -> torch.Tensor:
        return x @ self.A.T + u @ self.B.T


def small_policy(robot, seed: int = 0) -> LSTMPolicy:
    torch.manual_seed(seed)
    policy = LSTMPolicy(4, 2, robot.u_low, robot.u_high, layers=1, width=32)
    policy.set_normalisation(torch.zeros(4), torch.tensor([1.0, 0.5, 0.5, 0.5]))
    return policy


def test_improvement_makes_the_task_succeed(robot, spec) -> None:
    policy = small_policy(robot)
    sampler = uniform_sampler(robot.init["low"], robot.init["high"])
    cfg = ImproveConfig(n_rollouts=32, max_iterations=250, val_size=64, val_every=10)
    calls: list[tuple[int, float, dict]] = []
    stats = improve_policy(policy, TrueDynamics(robot.dt), spec, robot, sampler, cfg,
                           progress=lambda it, j, best: calls.append((it, j, best)))
    assert stats["initial_val_robustness"] < 0 and stats["initial_success"] == 0.0
    assert stats["best_val_robustness"] > 0.05
    assert stats["predicted_success"] >= 0.9
    assert len(calls) == stats["iterations"] == len(stats["objective"])
    assert calls[-1][2]["robustness"] == stats["best_val_robustness"]
    assert np.mean(stats["objective"][-20:]) > np.mean(stats["objective"][:20])

    # the kept policy, run through FastPolicy on the real simulated system, meets the spec
    system, rng = robot.make_system(), np.random.default_rng(123)
    classical = compile_formula(spec.formula, "classical")
    fast, runs = FastPolicy(policy), []
    for _ in range(20):
        x = system.reset(system.sample_initial_state(rng))
        fast.reset()
        traj = [x]
        for _ in range(spec.horizon):
            traj.append(system.step(fast(x)))
            x = traj[-1]
        runs.append(np.stack(traj))
    states = torch.tensor(np.stack(runs), dtype=torch.float32)
    rho = classical(robot.signals_of(states))
    assert float((rho > 0).float().mean()) >= 0.9


def test_same_seed_same_policy(robot, spec) -> None:
    model = DynamicsModel(4, 2, hidden=(16, 16), dropout=0.2)  # random masks must be seeded too
    sampler = uniform_sampler(robot.init["low"], robot.init["high"])
    cfg = ImproveConfig(n_rollouts=8, max_iterations=4, val_size=8, val_every=2)

    def run(seed: int) -> dict[str, torch.Tensor]:
        policy = small_policy(robot)
        improve_policy(policy, model, spec, robot, sampler, cfg,
                       generator=torch.Generator().manual_seed(seed), rng=np.random.default_rng(seed))
        return policy.state_dict()

    a, b, c = run(5), run(5), run(6)
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert not all(torch.equal(a[k], c[k]) for k in a)


def test_plateau_stop_and_model_left_untouched(robot, spec) -> None:
    model = DynamicsModel(4, 2, hidden=(16, 16), dropout=0.1)
    before = {k: v.clone() for k, v in model.state_dict().items()}
    policy = small_policy(robot)
    sampler = uniform_sampler(robot.init["low"], robot.init["high"])
    # min_delta this large means no step ever counts as an improvement of the smoothed objective
    cfg = ImproveConfig(n_rollouts=8, max_iterations=100, min_iterations=12, patience=5, min_delta=1e9,
                        val_size=8, val_every=50)
    stats = improve_policy(policy, model, spec, robot, sampler, cfg)
    assert stats["stopped"] == "plateau" and stats["iterations"] == 12
    assert [row[0] for row in stats["val_curve"]] == [0, 12]  # validated when stopping, too
    assert all(torch.equal(v, before[k]) for k, v in model.state_dict().items())
    assert all(p.requires_grad for p in model.parameters())


class NaNDynamics(TrueDynamics):
    def forward(self, x: torch.Tensor, u: torch.Tensor, masks: None = None) -> torch.Tensor:
        return super().forward(x, u) * float("nan")


def test_non_finite_steps_are_skipped(robot, spec) -> None:
    policy = small_policy(robot)
    before = {k: v.clone() for k, v in policy.state_dict().items()}
    sampler = uniform_sampler(robot.init["low"], robot.init["high"])
    stats = improve_policy(policy, NaNDynamics(robot.dt), spec, robot, sampler,
                           ImproveConfig(n_rollouts=4, max_iterations=100, val_size=4))
    assert stats["stopped"] == "non_finite" and stats["iterations"] == stats["skipped_steps"] == 20
    assert all(torch.equal(v, before[k]) for k, v in policy.state_dict().items())
