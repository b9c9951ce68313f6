"""The LSTM policy ``u_t = pi(x_0..x_t)`` (paper Sec. IV-B) and its fast single-step twin.

Layers (``L`` LSTM layers of width ``H``, torch's gate order i, f, g, o)::

    z_0 = (x_t - mu) / s                                     standardised state (buffers)
    [i f g o] = W_ih^l z_(l-1) + W_hh^l h_(t-1)^l + b^l      l = 1..L
    c_t^l = sigmoid(f) c_(t-1)^l + sigmoid(i) tanh(g),   h_t^l = sigmoid(o) tanh(c_t^l),  z_l = h_t^l
    u_t = low + (high - low) (tanh(W z_L + b) + 1) / 2      always inside the box

The hidden state ``(h, c)`` carries the memory an STL task needs (which goal was visited, for how
long). :class:`FastPolicy` runs the same equations on preallocated numpy arrays for control on
the robot: no autograd, no torch dispatch, about ten numpy calls per layer.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any, NamedTuple

import numpy as np
import torch
from torch import Tensor, nn

from stlctl.learn.config import PolicyConfig

Hidden = tuple[tuple[Tensor, ...], tuple[Tensor, ...]]
"""``(h, c)``: per layer a ``(B, width)`` tensor each (lists of layers, not one stacked tensor: a
closed-loop rollout then needs no stack/unbind per step)."""


class StepWeights(NamedTuple):
    """The policy's weights arranged for :meth:`LSTMPolicy.step`; build once per rollout.

    ``layers``: per LSTM layer ``(W_ih^T, W_hh^T, b_ih + b_hh)`` with gate columns in the order
    (i, f, o, g) and, in layer 1, the input standardisation folded in; ``u = mid + half tanh(z W + b)``.
    """

    layers: list[tuple[Tensor, Tensor, Tensor]]
    head_w: Tensor
    head_b: Tensor
    mid: Tensor
    half: Tensor


class LSTMPolicy(nn.Module):
    """LSTM (layers x width) -> linear -> tanh -> scaled to ``[u_low, u_high]``."""

    def __init__(self, n_state: int, n_control: int, u_low: Sequence[float], u_high: Sequence[float],
                 layers: int = 3, width: int = 64, head_gain: float = 0.1) -> None:
        super().__init__()
        low = torch.as_tensor(u_low, dtype=torch.float32).reshape(-1)
        high = torch.as_tensor(u_high, dtype=torch.float32).reshape(-1)
        if low.numel() != n_control or high.numel() != n_control or bool((low > high).any()):
            raise ValueError(f"u_low/u_high must be {n_control} numbers with low <= high")
        self.n, self.m, self.layers, self.width = n_state, n_control, layers, width
        self.lstm = nn.LSTM(n_state, width, num_layers=layers, batch_first=True)
        self.head = nn.Linear(width, n_control)
        with torch.no_grad():  # small output weights: start near the box centre with tanh unsaturated
            self.head.weight.mul_(head_gain)
            self.head.bias.zero_()
        self.register_buffer("u_low", low)
        self.register_buffer("u_high", high)
        self.register_buffer("x_mean", torch.zeros(n_state))
        self.register_buffer("x_std", torch.ones(n_state))

    @classmethod
    def from_config(cls, robot: Any, cfg: PolicyConfig) -> LSTMPolicy:
        """For a :class:`~stlctl.robots.descriptor.RobotSpec` (its sizes and control box)."""
        return cls(robot.n_state, robot.n_control, robot.u_low, robot.u_high, cfg.layers, cfg.width, cfg.head_gain)

    @torch.no_grad()
    def set_normalisation(self, mean: Tensor, std: Tensor, min_std: float = 1e-2) -> None:
        """Input standardisation ``(x - mean) / max(std, min_std)``, e.g. from the model's data.

        The floor matters for states that never vary where the statistics came from (velocities
        at rest in an initial-state distribution): dividing by a tiny std would explode later.
        """
        self.x_mean.copy_(torch.as_tensor(mean, dtype=self.x_mean.dtype).reshape(-1))
        self.x_std.copy_(torch.as_tensor(std, dtype=self.x_std.dtype).reshape(-1).clamp_min(min_std))

    def initial_state(self, batch: int) -> Hidden:
        z = torch.zeros(batch, self.width, dtype=self.x_mean.dtype, device=self.x_mean.device)
        return (z,) * self.layers, (z,) * self.layers

    def _squash(self, z: Tensor) -> Tensor:
        return self.u_low + (self.u_high - self.u_low) * (torch.tanh(self.head(z)) + 1.0) * 0.5

    def forward(self, xs: Tensor, hidden: Hidden | None = None) -> Tensor:
        """Controls ``(B, T, m)`` for a state sequence ``(B, T, n)`` (equal to iterating :meth:`step`).

        Open loop over given states (replaying recorded runs); closed-loop rollouts use :meth:`step`.
        """
        packed = None if hidden is None else (torch.stack(hidden[0]), torch.stack(hidden[1]))
        out, _ = self.lstm((xs - self.x_mean) / self.x_std, packed)
        return self._squash(out)

    def step_weights(self) -> StepWeights:
        """The weights arranged for :meth:`step` (differentiable: gradients reach the parameters).

        Gate rows reordered to (i, f, o, g): one ``split`` and one ``chunk`` then cut the gates, and
        their backward is two ``cat`` instead of a zero-filled copy per slice. Layer 1 absorbs the
        standardisation, ``W (x - mu) / s = (W / s) x - W mu / s``, saving two ops a step.
        """
        p, H = self.lstm, self.width
        order = torch.cat([torch.arange(0, 2 * H), torch.arange(3 * H, 4 * H), torch.arange(2 * H, 3 * H)])
        order = order.to(self.x_mean.device)
        layers = []
        for k in range(self.layers):
            w_ih, w_hh = getattr(p, f"weight_ih_l{k}"), getattr(p, f"weight_hh_l{k}")
            b = getattr(p, f"bias_ih_l{k}") + getattr(p, f"bias_hh_l{k}")
            if k == 0:
                b = b - w_ih @ (self.x_mean / self.x_std)
                w_ih = w_ih / self.x_std
            layers.append((w_ih[order].t(), w_hh[order].t(), b[order]))
        return StepWeights(layers, self.head.weight.t(), self.head.bias,
                           (self.u_high + self.u_low) * 0.5, (self.u_high - self.u_low) * 0.5)

    def step(self, x: Tensor, hidden: Hidden | None = None, *,
             weights: StepWeights | None = None) -> tuple[Tensor, Hidden]:
        """One control step: ``x (B, n)`` and the previous hidden state -> ``(u (B, m), hidden)``.

        The cell equations written out instead of ``nn.LSTM`` on a length-1 sequence, which on CPU
        goes to oneDNN with a slower per-step backward (see benchmarks/learning.py). Pass
        ``weights=policy.step_weights()`` to arrange the weights once for all steps of a rollout.
        """
        if hidden is None:
            hidden = self.initial_state(x.shape[0])
        if weights is None:
            weights = self.step_weights()
        H = self.width
        z = x
        hs, cs = [], []
        for (w_ih, w_hh, b), h, c in zip(weights.layers, hidden[0], hidden[1], strict=True):
            sig, g = torch.addmm(torch.addmm(b, z, w_ih), h, w_hh).split([3 * H, H], 1)
            i, f, o = torch.sigmoid(sig).chunk(3, 1)
            c = torch.addcmul(f * c, i, torch.tanh(g))
            z = o * torch.tanh(c)
            hs.append(z)
            cs.append(c)
        u = torch.addcmul(weights.mid, weights.half, torch.tanh(torch.addmm(weights.head_b, z, weights.head_w)))
        return u, (tuple(hs), tuple(cs))

    def extra_repr(self) -> str:
        return f"n={self.n}, m={self.m}, layers={self.layers}, width={self.width}"


class FastPolicy:
    """Single-step inference of an :class:`LSTMPolicy` on preallocated numpy arrays (float32 by default).

    A snapshot: the weights are copied at construction, so build a new one after training. Per
    layer ``k`` the buffer ``v_k = [z_(k-1); h^k; 1]`` meets one matrix ``[W_ih W_hh b]`` whose rows
    are reordered to (i, f, o, g) with the sigmoid rows halved, so that the gates cost one
    matrix-vector product and ``sigmoid(a) = (1 + tanh(a / 2)) / 2`` one tanh over three blocks.
    Layer 1 has the input standardisation folded in; the head has the box scaling folded in.
    About a dozen numpy calls per layer, no allocation per step.

    float32, as the policy was trained: the folding is done in float64 and rounded once. On the
    robot the weights (~0.7 MB for 3 x 64 in float64) are evicted from cache by every physics
    step, and half the bytes measured 0.045 vs 0.057 ms per cold step (Baxter, 3 x 64).
    """

    def __init__(self, policy: LSTMPolicy, dtype: type = np.float32) -> None:
        sd = {k: v.detach().cpu().double().numpy() for k, v in policy.state_dict().items()}
        self.n, self.m, self.layers, H = policy.n, policy.m, policy.layers, policy.width
        self.H = H
        order = np.r_[0:2 * H, 3 * H:4 * H, 2 * H:3 * H]
        half = np.r_[np.full(3 * H, 0.5), np.ones(H)][:, None]
        inv_std, mean = 1.0 / sd["x_std"], sd["x_mean"]
        self.W, self.v = [], []
        for k in range(self.layers):
            w_ih, w_hh = sd[f"lstm.weight_ih_l{k}"], sd[f"lstm.weight_hh_l{k}"]
            b = sd[f"lstm.bias_ih_l{k}"] + sd[f"lstm.bias_hh_l{k}"]
            if k == 0:  # W (x - mean) / std = (W / std) x - W (mean / std)
                b = b - w_ih @ (mean * inv_std)
                w_ih = w_ih * inv_std[None, :]
            self.W.append(np.ascontiguousarray(np.hstack([w_ih, w_hh, b[:, None]])[order] * half, dtype=dtype))
            v = np.zeros(w_ih.shape[1] + H + 1, dtype=dtype)
            v[-1] = 1.0
            self.v.append(v)
        low, high = sd["u_low"], sd["u_high"]
        self.u_half, self.u_mid = 0.5 * (high - low), 0.5 * (high + low)  # u = mid + half tanh(.), float64
        self.head = np.ascontiguousarray(np.hstack([sd["head.weight"], sd["head.bias"][:, None]]), dtype=dtype)
        self.c = [np.zeros(H, dtype=dtype) for _ in range(self.layers)]
        self.gates = np.zeros(4 * H, dtype=dtype)
        self.tmp = np.zeros(H, dtype=dtype)
        self.u = np.zeros(self.m, dtype=dtype)
        self._h = [v[v.shape[0] - H - 1: v.shape[0] - 1] for v in self.v]  # views: h^k inside v_k
        self._hz = self.v[-1][self.v[-1].shape[0] - H - 1:]  # [h^L; 1], the head's input

    def reset(self) -> None:
        """Zero the hidden state (start of a new run)."""
        for v in self.v:
            v[:-1] = 0.0
        for c in self.c:
            c.fill(0.0)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        """``u (m,)`` for the state ``x (n,)``; advances the hidden state."""
        H, g, tmp = self.H, self.gates, self.tmp
        self.v[0][: self.n] = x
        for k in range(self.layers):
            c, h = self.c[k], self._h[k]
            np.dot(self.W[k], self.v[k], out=g)
            np.tanh(g, out=g)             # i, f, o: tanh(a / 2); g: tanh(a)
            sig = g[: 3 * H]
            sig += 1.0
            sig *= 0.5                    # sigmoid(a) for i, f, o
            c *= g[H: 2 * H]
            np.multiply(g[:H], g[3 * H:], out=tmp)
            c += tmp
            np.tanh(c, out=h)
            h *= g[2 * H: 3 * H]
            if k + 1 < self.layers:
                self.v[k + 1][:H] = h
        np.dot(self.head, self._hz, out=self.u)
        np.tanh(self.u, out=self.u)
        return self.u_mid + self.u_half * self.u  # a new float64 array
