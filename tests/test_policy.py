"""The LSTM policy: box bounds, sequence == iterated steps, the numpy fast path, save/load."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from stlctl.learn import FastPolicy, LSTMPolicy
from stlctl.learn.checkpoint import load_policy, save

torch.set_num_threads(1)

LOW, HIGH = [0.0, -1.5707963, -8.0], [0.75, 1.5707963, 3.0]  # asymmetric, as a unicycle's v >= 0


def make_policy(seed: int = 0, layers: int = 3, width: int = 64) -> LSTMPolicy:
    torch.manual_seed(seed)
    policy = LSTMPolicy(5, 3, LOW, HIGH, layers=layers, width=width)
    with torch.no_grad():  # outputs spread over the box rather than near its centre
        policy.head.weight.mul_(30.0)
        policy.head.bias.uniform_(-1, 1)
    policy.set_normalisation(torch.tensor([0.5, -1.0, 0.0, 2.0, 0.0]), torch.tensor([2.0, 0.5, 1.0, 3.0, 0.0]))
    return policy


def states(batch: int, steps: int, seed: int = 1, scale: float = 1.0) -> torch.Tensor:
    g = torch.Generator().manual_seed(seed)
    return scale * torch.randn(batch, steps, 5, generator=g).cumsum(1) * 0.3


def test_controls_stay_in_the_box() -> None:
    policy = make_policy()
    low, high = torch.tensor(LOW), torch.tensor(HIGH)
    with torch.no_grad():
        for gain in (1.0, 1e4):  # 1e4: saturated tanh, where rounding could step outside
            policy.head.weight.mul_(gain)
            for scale in (1.0, 1e3):  # also states far outside the standardisation's range
                us = policy(states(64, 20, scale=scale))
                assert bool((us >= low).all()) and bool((us <= high).all())
                u, _ = policy.step(states(64, 1, scale=scale)[:, 0])
                assert bool((u >= low).all()) and bool((u <= high).all())
        # the whole box is reachable: the ends are the images of tanh = -1 and +1
        policy.head.weight.zero_()
        for bias, end in ((-50.0, low), (50.0, high), (0.0, (low + high) / 2)):
            policy.head.bias.fill_(bias)
            u, _ = policy.step(states(2, 1)[:, 0])
            assert torch.allclose(u, end.expand(2, 3), atol=1e-6)
    with pytest.raises(ValueError):
        LSTMPolicy(5, 3, [0.0, 0.0], [1.0, 1.0])


def test_forward_equals_iterated_step() -> None:
    policy = make_policy()
    xs = states(7, 25)
    with torch.no_grad():
        seq = policy(xs)
        hidden, out = None, []
        for t in range(xs.shape[1]):
            u, hidden = policy.step(xs[:, t], hidden)
            out.append(u)
        stepped = torch.stack(out, 1)
        # continuing a sequence from a carried hidden state matches too
        tail = policy(xs[:, 10:], hidden=_hidden_after(policy, xs[:, :10]))
    assert torch.allclose(seq, stepped, atol=1e-5)
    assert torch.allclose(seq[:, 10:], tail, atol=1e-5)


def _hidden_after(policy: LSTMPolicy, xs: torch.Tensor):
    hidden = None
    for t in range(xs.shape[1]):
        _, hidden = policy.step(xs[:, t], hidden)
    return hidden


@pytest.mark.parametrize("layers,width", [(3, 64), (1, 16)])
def test_fast_policy_matches_step(layers: int, width: int) -> None:
    policy = make_policy(layers=layers, width=width)
    fast = FastPolicy(policy)
    xs = states(1, 50, seed=4)[0]
    for _ in range(2):  # twice: reset() must bring back the initial hidden state
        fast.reset()
        hidden, worst = None, 0.0
        with torch.no_grad():
            for t in range(50):
                u, hidden = policy.step(xs[t: t + 1], hidden)
                uf = fast(xs[t].numpy())
                assert isinstance(uf, np.ndarray) and uf.shape == (3,)
                worst = max(worst, float(np.abs(uf - u[0].double().numpy()).max()))
        assert worst < 1e-5


def test_gradients_reach_every_weight() -> None:
    policy = make_policy(layers=2, width=8)
    u, hidden = policy.step(states(4, 1)[:, 0])
    u2, _ = policy.step(states(4, 1, seed=2)[:, 0], hidden)
    (u.sum() + u2.sum()).backward()
    for name, p in policy.named_parameters():
        assert p.grad is not None and float(p.grad.abs().sum()) > 0, name


def test_save_load_round_trip(tmp_path) -> None:
    policy = make_policy()
    xs = states(3, 12)
    torch.save(policy.state_dict(), tmp_path / "policy_sd.pt")
    fresh = LSTMPolicy(5, 3, LOW, HIGH)  # other weights, default normalisation
    fresh.load_state_dict(torch.load(tmp_path / "policy_sd.pt", weights_only=True))
    loaded = load_policy(save(policy, tmp_path / "policy.pt"))
    with torch.no_grad():
        assert torch.equal(fresh(xs), policy(xs))
        assert torch.equal(loaded(xs), policy(xs))
        assert torch.equal(loaded.x_std, policy.x_std)
    ckpt = torch.load(tmp_path / "policy.pt", weights_only=True)
    assert ckpt["versions"]["torch"] == torch.__version__ and ckpt["kind"] == "LSTMPolicy"
