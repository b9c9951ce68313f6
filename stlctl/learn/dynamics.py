"""The learned affine dynamics model with dropout (paper Sec. IV-A).

In standardised coordinates ``x~ = (x - mu_x) / s_x``, ``u~ = u / s_u`` and
``d~ = (x' - x - mu_d) / s_d`` two MLPs give the drift and the control matrix::

    d~ = F~(x~; Z_f) + G~(x~; Z_g) u~          F~: R^n -> R^n,   G~: R^n -> R^(n x m)

so in physical units (the form the safety filter needs, :meth:`DynamicsModel.fg`)::

    x' = F(x) + G(x) u,   F(x) = x + mu_d + s_d * F~(x~),   G(x) = diag(s_d) G~(x~) diag(1 / s_u)

Controls are scaled but *not* centred: a centred ``u~`` would add ``G~(x) c`` to the drift, which
no change of F's weights can absorb, and warm starts (below) need every change of the
standardisation statistics to be absorbed exactly into the first and last layers.

Dropout convention: inverted dropout. A mask entry is ``Bernoulli(1 - p) / (1 - p)``, so the
deterministic form (``masks=None``: every node on, no scaling) is the mean over masks of each
layer's input. This equals the paper's convention (train unscaled, scale by ``1 - p`` at test) up
to a reparametrisation of the next layer's weights.

(sin, cos) state pairs are projected back onto the unit circle after every predicted step.

The safety filter does not know this class: it asks for two callables, ``dynamics(x) -> (F, G)``
and ``covariance(x, u) -> Sigma``, which :meth:`DynamicsModel.filter_callables` supplies (the
protocol ``stlctl.safety.FilterModel``). Training is in :mod:`stlctl.learn.model`.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import torch
from torch import Tensor, nn

from stlctl.learn.config import ModelConfig
from stlctl.learn.fastmodel import NumpyModel

Masks = tuple[Tensor, ...]
"""One ``(B, width)`` tensor per hidden layer: F's layers first, then G's."""

STD_FLOOR = 1e-6  # a standardisation std below this (a state that never moves) is taken as this


def renormalise_sincos(x: Tensor, pairs: Sequence[tuple[int, int]]) -> Tensor:
    """Project each ``(x[..., i], x[..., j])`` pair onto the unit circle; other entries unchanged."""
    if not pairs:
        return x
    si = torch.tensor([p[0] for p in pairs], device=x.device)
    ci = torch.tensor([p[1] for p in pairs], device=x.device)
    s, c = x.index_select(-1, si), x.index_select(-1, ci)
    r = torch.sqrt(s * s + c * c).clamp_min(1e-8)  # keeps a pair predicted at the origin finite
    out = x.index_copy(-1, si, s / r)
    return out.index_copy(-1, ci, c / r)


class _MLP(nn.Module):
    """Linear-ReLU stack with an externally given multiplicative mask after every hidden layer."""

    def __init__(self, n_in: int, hidden: Sequence[int], n_out: int) -> None:
        super().__init__()
        sizes = [n_in, *hidden]
        self.hidden = nn.ModuleList(nn.Linear(a, b) for a, b in zip(sizes[:-1], sizes[1:], strict=True))
        self.out = nn.Linear(sizes[-1], n_out)

    def forward(self, x: Tensor, masks: Sequence[Tensor] | None) -> Tensor:
        for i, layer in enumerate(self.hidden):
            x = torch.relu(layer(x))
            if masks is not None:
                x = x * masks[i]
        return self.out(x)


class DynamicsModel(nn.Module):
    """``x' = x + F(x) + G(x) u`` (F residual): two MLPs with dropout; inputs/outputs standardised."""

    def __init__(self, n_state: int, n_control: int, hidden: Sequence[int] = (128, 128),
                 dropout: float = 0.05, sincos_pairs: Sequence[tuple[int, int]] = ()) -> None:
        super().__init__()
        if not 0.0 <= dropout < 1.0:
            raise ValueError(f"dropout must be in [0, 1), got {dropout}")
        self.n, self.m, self.p = n_state, n_control, float(dropout)
        self.hidden_sizes = tuple(int(h) for h in hidden)
        self.sincos_pairs = tuple((int(i), int(j)) for i, j in sincos_pairs)
        self.f_net = _MLP(n_state, self.hidden_sizes, n_state)
        self.g_net = _MLP(n_state, self.hidden_sizes, n_state * n_control)
        for name, size in (("x_mean", n_state), ("d_mean", n_state)):
            self.register_buffer(name, torch.zeros(size))
        for name, size in (("x_std", n_state), ("d_std", n_state), ("u_scale", n_control)):
            self.register_buffer(name, torch.ones(size))
        self.register_buffer("normalised", torch.tensor(False))

    @classmethod
    def from_config(cls, robot: Any, cfg: ModelConfig) -> DynamicsModel:
        """For a :class:`~stlctl.robots.descriptor.RobotSpec` (its sizes and sin/cos pairs)."""
        return cls(robot.n_state, robot.n_control, cfg.hidden, cfg.dropout, robot.sincos_pairs)

    # ------------------------------------------------------------------ standardisation
    @torch.no_grad()
    def set_normalisation(self, X: Tensor, U: Tensor, Xnext: Tensor) -> None:
        """Standardisation statistics from a data set, *without changing the function computed*.

        With new statistics (primed) the first layers of both MLPs and the output layers are
        rewritten so that every prediction stays the same (exactly, up to rounding)::

            W1' = W1 diag(s_x' / s_x),          b1' = b1 + W1 ((mu_x' - mu_x) / s_x)
            F~' = (s_d F~ + mu_d - mu_d') / s_d',  G~'_ij = G~_ij (s_d,i / s_d',i) (s_u',j / s_u,j)

        so a warm start continues from the previous model instead of from a scrambled one. The
        first call (``normalised`` False) only sets the statistics: folding them into freshly
        initialised weights would undo the conditioning that standardising is for.
        """
        d = Xnext - X
        x_mean, x_std = X.mean(0), X.std(0).clamp_min(STD_FLOOR)
        d_mean, d_std = d.mean(0), d.std(0).clamp_min(STD_FLOOR)
        u_scale = U.pow(2).mean(0).sqrt().clamp_min(STD_FLOOR)  # RMS: a scale without centring
        if bool(self.normalised):
            self._fold(x_mean, x_std, d_mean, d_std, u_scale)
        self.x_mean.copy_(x_mean)
        self.x_std.copy_(x_std)
        self.d_mean.copy_(d_mean)
        self.d_std.copy_(d_std)
        self.u_scale.copy_(u_scale)
        self.normalised.fill_(True)

    @torch.no_grad()
    def _fold(self, x_mean: Tensor, x_std: Tensor, d_mean: Tensor, d_std: Tensor, u_scale: Tensor) -> None:
        for net in (self.f_net, self.g_net):
            first = net.hidden[0] if len(net.hidden) else net.out
            first.bias += first.weight @ ((x_mean - self.x_mean) / self.x_std)
            first.weight *= (x_std / self.x_std)[None, :]
        f_out = self.f_net.out
        f_out.bias.copy_((self.d_std * f_out.bias + self.d_mean - d_mean) / d_std)
        f_out.weight *= (self.d_std / d_std)[:, None]
        scale = ((self.d_std / d_std)[:, None] * (u_scale / self.u_scale)[None, :]).reshape(-1)
        self.g_net.out.weight *= scale[:, None]
        self.g_net.out.bias *= scale

    # ------------------------------------------------------------------ masks
    def sample_masks(self, batch: int, generator: torch.Generator | None = None) -> Masks:
        """Inverted-dropout masks for ``batch`` model samples, one ``(batch, width)`` per hidden layer.

        Hold them fixed over a whole rollout: row ``i`` is then one sampled model ``(f^i, g^i)``.
        """
        keep, dev = 1.0 - self.p, self.x_mean.device
        gdev = generator.device if generator is not None else dev  # a CPU generator may drive a GPU model
        out = []
        for width in self.hidden_sizes * 2:  # F's layers, then G's
            r = torch.rand(batch, width, generator=generator, device=gdev).to(dev)
            out.append((r < keep).to(self.x_mean.dtype) / keep)
        return tuple(out)

    # ------------------------------------------------------------------ prediction
    def standardised(self, x: Tensor, masks: Masks | None = None) -> tuple[Tensor, Tensor]:
        """``(F~ (B, n), G~ (B, n, m))`` at the standardised state; the training target's space."""
        xs = (x - self.x_mean) / self.x_std
        k = len(self.hidden_sizes)
        mf, mg = (None, None) if masks is None else (masks[:k], masks[k:])
        f = self.f_net(xs, mf)
        g = self.g_net(xs, mg).reshape(*x.shape[:-1], self.n, self.m)
        return f, g

    def delta_standardised(self, x: Tensor, u: Tensor, masks: Masks | None = None) -> Tensor:
        """``d~ = F~ + G~ u~`` for states ``(B, n)`` and controls ``(B, m)``."""
        f, g = self.standardised(x, masks)
        return f + (g @ (u / self.u_scale).unsqueeze(-1)).squeeze(-1)

    def forward(self, x: Tensor, u: Tensor, masks: Masks | None = None) -> Tensor:
        """Next state ``(B, n)``; ``masks=None`` is the deterministic model (all nodes on)."""
        x_next = x + self.d_mean + self.d_std * self.delta_standardised(x, u, masks)
        return renormalise_sincos(x_next, self.sincos_pairs)

    def fg(self, x: Tensor) -> tuple[Tensor, Tensor]:
        """Deterministic affine form in physical units: ``x' = F + G u`` before the sin/cos projection.

        ``x`` is ``(B, n)`` (or ``(n,)``, giving ``(n,)`` and ``(n, m)``).
        """
        f, g = self.standardised(x)
        F = x + self.d_mean + self.d_std * f
        G = self.d_std[:, None] * g / self.u_scale
        return F, G

    def moments(self, x: Tensor, u: Tensor, n_samples: int = 20,
                generator: torch.Generator | None = None) -> tuple[Tensor, Tensor]:
        """Moment matching over ``n_samples`` dropout masks: ``(mean (B, n), cov (B, n, n))``.

        One forward pass of ``n_samples * B`` rows; the covariance is the unbiased sample covariance
        ``sum_k (x'_k - mean)(x'_k - mean)^T / (N_z - 1)``, positive semi-definite by construction.
        """
        if n_samples < 2:
            raise ValueError(f"moments need n_samples >= 2, got {n_samples}")
        B = x.shape[0]
        masks = self.sample_masks(n_samples * B, generator)
        xr = x.unsqueeze(0).expand(n_samples, *x.shape).reshape(n_samples * B, -1)
        ur = u.unsqueeze(0).expand(n_samples, *u.shape).reshape(n_samples * B, -1)
        ys = self(xr, ur, masks).reshape(n_samples, B, self.n)
        mean = ys.mean(0)
        dev = (ys - mean).permute(1, 2, 0)  # (B, n, N_z)
        cov = dev @ dev.transpose(1, 2) / (n_samples - 1)
        return mean, cov

    def extra_repr(self) -> str:
        return f"n={self.n}, m={self.m}, hidden={self.hidden_sizes}, dropout={self.p}"

    def filter_callables(self, n_z: int = 20, seed: int = 0, fast: bool = True,
                         generator: torch.Generator | None = None) -> tuple[Callable, Callable]:
        """``(dynamics, covariance)`` for the safety filter (``stlctl.safety.FilterModel``).

        ``dynamics(x (n,)) -> (F (n,), G (n, m))`` is the deterministic affine form :meth:`fg`;
        ``covariance(x, u) -> (n, n)`` the moment-matched covariance of ``x'`` over ``n_z`` dropout
        masks (as :meth:`moments`: unbiased, sin/cos pairs projected).

        ``fast`` (default): a numpy snapshot (:class:`~stlctl.learn.fastmodel.NumpyModel`, checked
        against :meth:`fg` when built; masks from numpy seeded by ``seed``, restarted by its
        ``reseed``), about 3x cheaper than torch at these sizes; take a new one after retraining.
        Otherwise torch (``generator`` draws the masks), without autograd, in the model's dtype.
        """
        if fast:
            snap = NumpyModel(self, n_z=n_z, seed=seed)
            return snap.dynamics, snap.covariance
        dtype = next(self.parameters()).dtype

        def dynamics(x: np.ndarray) -> tuple[Tensor, Tensor]:
            with torch.inference_mode():
                return self.fg(torch.as_tensor(x, dtype=dtype))

        def covariance(x: np.ndarray, u: np.ndarray) -> Tensor:
            with torch.inference_mode():
                xt, ut = torch.as_tensor(x, dtype=dtype)[None], torch.as_tensor(u, dtype=dtype)[None]
                return self.moments(xt, ut, n_samples=n_z, generator=generator)[1][0]

        return dynamics, covariance
