"""The hand-written rollout of ``benchmarks/fused_rollout.py`` against the autograd rollout.

``benchmarks/learning.py`` times both side by side (issue 14 §3); this checks that they compute
the same thing: the same states (bit for bit with ``exact=True``, to float rounding with the fused
products), the same objective and the same policy gradient to float32 tolerance, on a robot
without (Baxter-sized point mass) and with sin/cos state pairs (the unicycle, whose projection has
its own adjoint).
"""

from __future__ import annotations

import importlib.util
from pathlib import Path

import numpy as np
import pytest
import torch

from stlctl.learn import DynamicsModel, LSTMPolicy, rollout
from stlctl.robots.descriptor import load_robot
from stlctl.spec import load_spec
from stlctl.spec.robustness import compile_formula

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("fused_rollout", ROOT / "benchmarks" / "fused_rollout.py")
assert _spec is not None and _spec.loader is not None
fused = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(fused)


def _setup(robot_name: str, spec_name: str, layers: int, hidden: tuple[int, ...]):
    robot = load_robot(robot_name)
    spec = load_spec(ROOT / "specs" / f"{spec_name}.stl", robot)
    torch.manual_seed(3)
    model = DynamicsModel(robot.n_state, robot.n_control, hidden=hidden, dropout=0.1,
                          sincos_pairs=robot.sincos_pairs)
    g, rng = torch.Generator().manual_seed(0), np.random.default_rng(1)
    system = robot.make_system()
    try:
        starts = torch.as_tensor(np.array([system.sample_initial_state(rng) for _ in range(24)]), dtype=torch.float32)
    finally:
        getattr(system, "close", lambda: None)()
    X = starts.repeat(21, 1)[:500] + 0.3 * torch.randn(500, robot.n_state, generator=g)
    U = torch.randn(500, robot.n_control, generator=g)
    model.set_normalisation(X, U, X + 0.05 * torch.randn(500, robot.n_state, generator=g))
    model.normalised.fill_(False)
    model.set_normalisation(X, U, X + 0.05 * torch.randn(500, robot.n_state, generator=g))
    policy = LSTMPolicy(robot.n_state, robot.n_control, robot.u_low, robot.u_high, layers=layers, width=16)
    policy.set_normalisation(X.mean(0), X.std(0))
    for p in model.parameters():
        p.requires_grad_(False)
    x0 = starts
    masks = model.sample_masks(24, torch.Generator().manual_seed(2))
    return robot, spec, model, policy, x0, masks


def _objective_and_grads(fn, robot, spec, model, policy, x0, masks):
    sound = compile_formula(spec.formula, "sound", nu=3.0)
    policy.zero_grad(set_to_none=True)
    states = fn(policy, model, x0, masks, spec.horizon)
    J = sound(robot.signals_of(states)).mean()
    J.backward()
    return states.detach(), float(J.detach()), [p.grad.clone() for p in policy.parameters()]


@pytest.mark.parametrize(("robot_name", "spec_name", "layers", "hidden"), [
    ("point_mass", "point_mass_reach", 3, (32, 32)),
    ("unicycle", "reach_avoid", 2, (24,)),
])
@pytest.mark.parametrize("exact", [True, False])
def test_same_states_objective_and_gradient(robot_name: str, spec_name: str, layers: int,
                                            hidden: tuple[int, ...], exact: bool) -> None:
    setup = _setup(robot_name, spec_name, layers, hidden)
    s0, j0, g0 = _objective_and_grads(rollout, *setup)
    s1, j1, g1 = _objective_and_grads(lambda *a: fused.fused_rollout(*a, exact=exact), *setup)
    if exact:
        assert torch.equal(s0, s1)
        assert j0 == j1
    else:
        torch.testing.assert_close(s1, s0, rtol=1e-5, atol=1e-5)
        assert j1 == pytest.approx(j0, rel=1e-5, abs=1e-6)
    assert any(float(g.abs().max()) > 0 for g in g0)
    for (name, _), a, b in zip(setup[3].named_parameters(), g0, g1, strict=True):
        scale = float(a.abs().max()) + 1e-12
        assert float((a - b).abs().max()) <= 1e-4 * scale, name  # float32 sums in another order
