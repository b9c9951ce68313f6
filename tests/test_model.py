"""The dropout dynamics model: learning a known affine system, masks, moments, training rules."""

from __future__ import annotations

import copy

import pytest
import torch

from stlctl.errors import UserError
from stlctl.learn import DynamicsModel, ModelConfig, ModelDivergedError, Transitions, renormalise_sincos, train_model
from stlctl.learn.checkpoint import CheckpointError, load_model, save
from stlctl.learn.model import TransitionsError
from stlctl.robots.point_mass import transition_matrices

torch.set_num_threads(1)

A, B = (torch.tensor(a, dtype=torch.float32) for a in transition_matrices(0.25))
LO, SPAN = torch.tensor([-2.0, -1.5, -1.0, -1.0]), torch.tensor([4.0, 3.0, 2.0, 2.0])


def double_integrator(n: int, seed: int, lo: torch.Tensor = LO, span: torch.Tensor = SPAN) -> Transitions:
    """Exact planar double-integrator transitions x' = A x + B u, states uniform in a box."""
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, 4, generator=g) * span + lo
    U = torch.rand(n, 2, generator=g) * 2 - 1
    return Transitions(X, U, X @ A.T + U @ B.T)


FAST = ModelConfig(batch_size=128, max_epochs=80, patience=10)


@pytest.fixture(scope="module")
def trained() -> DynamicsModel:
    torch.manual_seed(0)
    model = DynamicsModel(4, 2, hidden=(64, 64), dropout=0.05)
    train_model(model, double_integrator(1500, 0), FAST)
    return model


def test_learns_double_integrator_and_its_input_matrix(trained: DynamicsModel) -> None:
    test = double_integrator(400, 99)
    with torch.no_grad():
        err = (trained(test.X, test.U) - test.Xn).abs()
        F, G = trained.fg(test.X)
    assert float(err.mean()) < 0.01  # state ranges are 2-4 units: well under 1 %
    # G(x) is the true B everywhere (B's entries are 0, dt^2/2 = 0.031 and dt = 0.25)
    assert float((G.mean(0) - B).abs().max()) < 0.006
    assert float((G - B).abs().mean()) < 0.006
    assert float((F - test.X @ A.T).abs().mean()) < 0.01
    # the affine form is the forward pass (no sin/cos pairs here)
    with torch.no_grad():
        assert torch.allclose(F + (G @ test.U.unsqueeze(-1)).squeeze(-1), trained(test.X, test.U), atol=1e-5)


def test_masks_are_per_rollout_and_fixed_over_the_horizon() -> None:
    torch.manual_seed(1)
    model = DynamicsModel(4, 2, hidden=(32, 32), dropout=0.3)
    data = double_integrator(200, 1)
    model.set_normalisation(data.X, data.U, data.Xn)
    masks = model.sample_masks(6, torch.Generator().manual_seed(3))
    x0 = torch.zeros(6, 4) + torch.tensor([0.5, -0.2, 0.1, 0.0])
    us = torch.rand(10, 1, 2).expand(10, 6, 2)  # the same controls for every rollout

    def roll(x: torch.Tensor, m: tuple[torch.Tensor, ...] | None) -> torch.Tensor:
        xs = [x]
        for u in us[:, : x.shape[0]]:
            xs.append(model(xs[-1], u, m))
        return torch.stack(xs, 1)

    with torch.no_grad():
        a, b = roll(x0, masks), roll(x0, masks)
        row2 = roll(x0[2:3], tuple(m[2:3] for m in masks))
        det = roll(x0, None)
    assert torch.equal(a, b)  # same masks, same rollouts
    assert torch.allclose(a[2:3], row2, atol=1e-6)  # a rollout depends on its own masks only
    spread = (a[:, -1] - a[:, -1].mean(0)).abs().amax(0)
    assert float(spread.max()) > 1e-3  # same x0 and controls, different sampled models
    assert float((det[0] - det[1]).abs().max()) == 0.0  # deterministic form has no spread


def test_moments_covariance_psd_and_shrinks_with_data() -> None:
    query = double_integrator(200, 7)
    traces = []
    for n_data in (40, 1500):
        torch.manual_seed(0)
        model = DynamicsModel(4, 2, hidden=(64, 64), dropout=0.1)
        train_model(model, double_integrator(n_data, 5), ModelConfig(batch_size=32 if n_data < 100 else 128,
                                                                     max_epochs=80, patience=10))
        with torch.no_grad():
            mean, cov = model.moments(query.X, query.U, 20, torch.Generator().manual_seed(1))
            det = model(query.X, query.U)
        assert mean.shape == (200, 4) and cov.shape == (200, 4, 4)
        assert torch.allclose(cov, cov.transpose(1, 2), atol=1e-7)
        assert float(torch.linalg.eigvalsh(cov.double()).min()) > -1e-9
        assert float((mean - det).abs().mean()) < 0.05  # the mask mean is close to the all-on model
        traces.append(float(torch.diagonal(cov, dim1=1, dim2=2).sum(-1).mean()))
    assert traces[1] < 0.6 * traces[0], traces


def test_early_stopping_restores_best_weights() -> None:
    torch.manual_seed(2)
    data = double_integrator(120, 3)
    noisy = Transitions(data.X, data.U, data.Xn + 0.3 * torch.randn(data.Xn.shape))  # easy to overfit
    model = DynamicsModel(4, 2, hidden=(128, 128), dropout=0.0)
    snaps: dict[int, dict[str, torch.Tensor]] = {}
    stats = train_model(model, noisy, ModelConfig(batch_size=16, lr=1e-2, max_epochs=300, patience=5),
                        progress=lambda e, tr, va: snaps.__setitem__(e, copy.deepcopy(model.state_dict())))
    assert stats["stopped"] == "patience" and stats["epochs"] < 300
    assert stats["val_loss"] == min(stats["val_curve"]) < stats["val_curve"][-1]
    best = snaps[stats["best_epoch"]]
    assert all(torch.equal(v, best[k]) for k, v in model.state_dict().items())


def test_non_finite_loss_raises_and_keeps_best_weights() -> None:
    torch.manual_seed(0)
    data = double_integrator(300, 4)
    model = DynamicsModel(4, 2, hidden=(32, 32))
    train_model(model, data, ModelConfig(batch_size=64, max_epochs=3))
    before = copy.deepcopy(model.state_dict())
    with pytest.raises(ModelDivergedError) as info:
        train_model(model, data, ModelConfig(batch_size=64, max_epochs=20, lr=1e12))
    assert "diverged" in str(info.value)
    assert all(torch.isfinite(v).all() for v in model.state_dict().values())
    with torch.no_grad():
        ref = DynamicsModel(4, 2, hidden=(32, 32))
        ref.load_state_dict(before)
        # best weights = the warm-start weights (no epoch improved), re-expressed in the new statistics
        assert torch.allclose(model(data.X, data.U), ref(data.X, data.U), atol=1e-4)
    bad = Transitions(data.X.clone(), data.U, data.Xn)
    bad.X[0, 0] = float("nan")
    with pytest.raises(TransitionsError, match="NaN"):
        train_model(model, bad, FAST)
    assert issubclass(ModelDivergedError, UserError) and issubclass(TransitionsError, UserError)
    with pytest.raises(TransitionsError, match=r"too few .*: collect more \(n_init_runs, init_steps\)"):
        train_model(model, Transitions(data.X[:3], data.U[:3], data.Xn[:3]), FAST)
    # one transition left to fit has no spread to standardise by: refused, not a NaN "divergence"
    n = FAST.min_val + 1
    assert max(FAST.min_val, round(FAST.val_fraction * n)) == n - 1
    with pytest.raises(TransitionsError, match="at least 2"):
        train_model(model, Transitions(data.X[:n], data.U[:n], data.Xn[:n]), FAST)


def test_seed_decides_the_split_when_no_generator_is_given() -> None:
    data = double_integrator(200, 3)
    cfg = ModelConfig(batch_size=64, max_epochs=2)

    def fit(seed: int, global_seed: int) -> list[float]:
        torch.manual_seed(0)
        model = DynamicsModel(4, 2, hidden=(8,))
        torch.manual_seed(global_seed)  # torch's global stream must not matter
        return train_model(model, data, cfg, seed=seed)["val_curve"]

    assert fit(1, 10) == fit(1, 11) != fit(2, 10)


def test_warm_start_continues_from_previous_weights() -> None:
    torch.manual_seed(0)
    first = double_integrator(600, 10, lo=torch.tensor([-2.0, -1.5, -1.0, -1.0]),
                              span=torch.tensor([2.0, 3.0, 1.0, 2.0]))  # the west half only
    both = double_integrator(1200, 11)
    model = DynamicsModel(4, 2, hidden=(64, 64))
    train_model(model, first, FAST)
    probe = double_integrator(100, 12)
    with torch.no_grad():
        before = model(probe.X, probe.U)
        model.set_normalisation(both.X, both.U, both.Xn)  # new statistics are folded into the weights
        assert torch.allclose(model(probe.X, probe.U), before, atol=1e-4)
    warm = train_model(model, both, FAST)
    fresh = train_model(DynamicsModel(4, 2, hidden=(64, 64)), both, FAST)
    assert warm["val_loss_start"] < 0.2 * fresh["val_loss_start"]
    assert warm["val_loss"] <= warm["val_loss_start"]


def test_sincos_pairs_renormalised() -> None:
    x = torch.tensor([[1.0, 0.3, 0.4, 7.0], [2.0, -3.0, 4.0, 0.0]], requires_grad=True)
    y = renormalise_sincos(x, [(1, 2)])
    assert torch.allclose(y[:, 1] ** 2 + y[:, 2] ** 2, torch.ones(2))
    assert torch.equal(y[:, [0, 3]], x[:, [0, 3]])
    y.sum().backward()
    assert torch.isfinite(x.grad).all()
    model = DynamicsModel(4, 2, hidden=(16,), sincos_pairs=[(2, 3)])
    out = model(torch.randn(5, 4), torch.randn(5, 2))
    assert torch.allclose(out[:, 2] ** 2 + out[:, 3] ** 2, torch.ones(5), atol=1e-6)


def test_save_load_round_trip(trained: DynamicsModel, tmp_path) -> None:
    x, u = torch.randn(8, 4), torch.randn(8, 2)
    torch.save(trained.state_dict(), tmp_path / "sd.pt")
    fresh = DynamicsModel(4, 2, hidden=(64, 64), dropout=0.05)
    fresh.load_state_dict(torch.load(tmp_path / "sd.pt", weights_only=True))
    masks = trained.sample_masks(8, torch.Generator().manual_seed(0))
    with torch.no_grad():
        assert torch.equal(fresh(x, u), trained(x, u))
        assert torch.equal(fresh(x, u, masks), trained(x, u, masks))
    loaded = load_model(save(trained, tmp_path / "model.pt", meta={"cycle": 1}))
    with torch.no_grad():
        assert torch.equal(loaded(x, u), trained(x, u))
    assert issubclass(CheckpointError, UserError)
    with pytest.raises(CheckpointError, match="LSTMPolicy"):
        from stlctl.learn.checkpoint import load_policy
        load_policy(tmp_path / "model.pt")


def test_given_held_out_split_is_used_and_checked() -> None:
    data = double_integrator(200, 3)
    mask = torch.zeros(200, dtype=torch.bool)
    mask[::5] = True  # 40 held out
    cfg = ModelConfig(batch_size=64, max_epochs=2)
    stats = train_model(DynamicsModel(4, 2, hidden=(16,)), data, cfg, val_mask=mask)
    assert stats["n_val"] == 40 and stats["n_train"] == 160
    few = torch.zeros(200, dtype=torch.bool)
    few[:3] = True  # fewer than min_val: the random split of val_fraction is used instead
    stats = train_model(DynamicsModel(4, 2, hidden=(16,)), data, cfg, val_mask=few)
    assert stats["n_val"] == round(cfg.val_fraction * 200)
    with pytest.raises(ValueError, match="val_mask"):
        train_model(DynamicsModel(4, 2, hidden=(16,)), data, cfg, val_mask=mask[:10])
