"""A numpy snapshot of the learned dynamics model for the filter's per-step path.

At the filter's sizes (one state, 2 x 128 hidden units, N_z = 20 samples) a torch call costs its
per-operator dispatch, not its arithmetic: ``model.fg`` + ``model.moments`` take ~0.45 ms, the
same arithmetic in numpy ~0.1 ms. The snapshot reproduces :class:`stlctl.learn.dynamics.DynamicsModel`
exactly (checked against ``model.fg`` at construction)::

    x~ = (x - mu_x) / s_x,   h_l = relu(W_l h_{l-1} + b_l) * mask_l,   F~ = W_o h + b_o   (G~ likewise)
    F = x + mu_d + s_d * F~,   G = diag(s_d) G~ diag(1 / s_u),   x'_k = proj_sincos(F_k + G_k u)

with inverted-dropout masks ``Bernoulli(1 - p) / (1 - p)`` (all ones for the deterministic form).
:meth:`dynamics` runs the deterministic row and the ``n_z`` sampled rows in one batch and keeps
the samples; :meth:`covariance` (called right after, with the same ``x``) only forms ``x'_k``.
"""

from __future__ import annotations

import numpy as np
import torch


class NumpyModel:
    """``dynamics(x) -> (F, G)`` and ``covariance(x, u) -> Sigma`` of a ``DynamicsModel`` snapshot."""

    def __init__(self, model, n_z: int = 20, seed: int = 0, check: bool = True) -> None:
        def arr(t: torch.Tensor) -> np.ndarray:  # float32 as the model: half the matmul time of float64
            return t.detach().cpu().float().numpy().copy()

        def net(mlp) -> tuple[list[tuple[np.ndarray, np.ndarray]], tuple[np.ndarray, np.ndarray]]:
            return [(arr(lay.weight).T, arr(lay.bias)) for lay in mlp.hidden], (arr(mlp.out.weight).T,
                                                                               arr(mlp.out.bias))

        self.n, self.m, self.n_z = int(model.n), int(model.m), int(n_z)
        self.keep = 1.0 - float(model.p)
        self.f_hidden, self.f_out = net(model.f_net)
        self.g_hidden, self.g_out = net(model.g_net)
        stats = [t.detach().cpu().double().numpy().copy() for t in
                 (model.x_mean, model.x_std, model.d_mean, model.d_std, model.u_scale)]
        self.x_mean, self.x_std, self.d_mean, self.d_std, self.u_scale = stats
        widths = [W.shape[1] for W, _ in self.f_hidden + self.g_hidden]
        self.width, self.cuts = sum(widths), np.cumsum(widths)[:-1]
        self.pairs = np.array(model.sincos_pairs, dtype=np.int64).reshape(-1, 2)
        self.rng = np.random.default_rng(seed)
        self._x: np.ndarray | None = None
        if check:
            self._check(model)

    def reseed(self, seed: int) -> None:
        """Restart the mask stream at ``seed`` (and drop the cached samples), so what follows depends
        on ``seed`` alone and not on how many masks earlier calls drew (evaluation reseeds per run)."""
        self.rng = np.random.default_rng(seed)
        self._x = None

    def _mlp(self, xs: np.ndarray, hidden: list, out: tuple, masks: list) -> np.ndarray:
        """Every row sees the same input ``xs (n,)``: the first layer is computed once, then masked."""
        if not hidden:  # no hidden layer, no dropout: every row is the deterministic model
            return np.tile(xs @ out[0] + out[1], (self.n_z + 1, 1))
        W, b = hidden[0]
        h = masks[0] * np.maximum(xs @ W + b, 0.0)
        for (W, b), mk in zip(hidden[1:], masks[1:], strict=True):
            h = np.maximum(h @ W + b, 0.0)
            h *= mk
        return h @ out[0] + out[1]

    def _masks(self) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """Masks of every hidden layer of both nets from one draw; row 0 is the deterministic model."""
        mk = self.rng.random((self.n_z + 1, self.width), dtype=np.float32) < self.keep
        mk = mk * np.float32(1.0 / self.keep)
        mk[0] = 1.0
        parts = np.split(mk, self.cuts, axis=1)
        k = len(self.f_hidden)
        return parts[:k], parts[k:]

    def dynamics(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``F (n,), G (n, m)`` of the deterministic model; also samples ``n_z`` masked models at ``x``."""
        x = np.asarray(x, dtype=np.float64)
        xs = ((x - self.x_mean) / self.x_std).astype(np.float32)
        mf, mg = self._masks()
        f = self._mlp(xs, self.f_hidden, self.f_out, mf).astype(np.float64)
        g = self._mlp(xs, self.g_hidden, self.g_out, mg).astype(np.float64).reshape(-1, self.n, self.m)
        F = x + self.d_mean + self.d_std * f
        G = self.d_std[:, None] * g / self.u_scale
        self._x, self._F, self._G = x.copy(), F[1:], G[1:]
        return F[0], G[0]

    def covariance(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """Unbiased sample covariance of ``x'_k = proj(F_k + G_k u)`` over the ``n_z`` masked models."""
        x = np.asarray(x, dtype=np.float64)
        if self._x is None or not np.array_equal(self._x, x):
            self.dynamics(x)
        ys = self._F + self._G @ np.asarray(u, dtype=np.float64)
        if self.pairs.size:
            s, c = ys[:, self.pairs[:, 0]], ys[:, self.pairs[:, 1]]
            r = np.maximum(np.sqrt(s * s + c * c), 1e-8)
            ys[:, self.pairs[:, 0]], ys[:, self.pairs[:, 1]] = s / r, c / r
        dev = ys - ys.mean(0)
        return dev.T @ dev / (self.n_z - 1)

    def _check(self, model) -> None:
        x = self.x_mean + self.x_std * np.random.default_rng(1).standard_normal(self.n)
        dtype = next(model.parameters()).dtype
        with torch.inference_mode():
            F_t, G_t = model.fg(torch.as_tensor(x, dtype=dtype))
        F, G = self.dynamics(x)
        self._x = None
        for name, a, b in (("F", F, F_t), ("G", G, G_t)):
            b = b.double().numpy()
            if not np.allclose(a, b, rtol=1e-4, atol=1e-5 * (1.0 + np.abs(b).max())):
                raise ValueError(f"numpy snapshot disagrees with model.fg on {name} "
                                 f"(max diff {np.abs(a - b).max():.3g}): has DynamicsModel changed?")


class EnsembleNumpyModel:
    """The filter's model as the mean of several fitted models: ``dynamics(x) -> (mean F_i, mean G_i)``
    and ``covariance(x, u) -> mean Sigma_i`` (each member's dropout covariance at ``x``, ``u``).

    Averaging K models fitted to bootstrap resamples of the data removes most of one fit's luck: on
    Baxter's first data the one-step barrier error of single fits spread over 0.050-0.079 (RMS, on the
    first policy's runs), and the seed whose filter failed had drawn a 0.071 one. The covariance is the
    members' *within*-model one, not the spread between their means: on the same runs, adding that
    spread widened the margins and made the filter's corrections, and the arm's failures, larger.
    """

    def __init__(self, models, n_z: int = 20, seed: int = 0) -> None:
        if not models:
            raise ValueError("an ensemble needs at least one model")
        self.members = [NumpyModel(m, n_z=n_z, seed=seed) for m in models]
        self.n, self.m, self.n_z = self.members[0].n, self.members[0].m, n_z
        self.reseed(seed)

    def reseed(self, seed: int) -> None:
        """Restart every member's mask stream, each from its own child of ``seed``."""
        for i, member in enumerate(self.members):
            member.reseed(int(np.random.SeedSequence([int(seed), i]).generate_state(1)[0]))

    def dynamics(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        parts = [member.dynamics(x) for member in self.members]
        return np.mean([F for F, _ in parts], 0), np.mean([G for _, G in parts], 0)

    def covariance(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        return np.mean([member.covariance(x, u) for member in self.members], 0)
