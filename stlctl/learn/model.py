"""Fitting the dynamics model to transitions (paper Sec. IV-A): :func:`train_model`.

The model itself, :class:`~stlctl.learn.dynamics.DynamicsModel`, lives in
:mod:`stlctl.learn.dynamics` and is re-exported here, so ``from stlctl.learn.model import
DynamicsModel, Transitions, train_model`` keeps working.
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch import Tensor

from stlctl.errors import UserError
from stlctl.learn.config import ModelConfig
from stlctl.learn.dynamics import DynamicsModel, renormalise_sincos

__all__ = ["DynamicsModel", "ModelDivergedError", "Transitions", "TransitionsError", "renormalise_sincos",
           "train_model"]


class ModelDivergedError(UserError, RuntimeError):
    """Model training produced a non-finite loss; the best weights seen so far are back in place.

    A user error: the settings (learning rate) or the data (outliers) cause it, and the message
    says which to change."""

    def __init__(self, epoch: int, best_val: float) -> None:
        self.epoch, self.best_val = epoch, best_val
        super().__init__(f"model training diverged (non-finite loss) in epoch {epoch}; the best weights so "
                         f"far (held-out loss {best_val:.4g}) were restored. Lower the learning rate "
                         f"or check the data for outliers.")


class TransitionsError(UserError, ValueError):
    """The data cannot train a model: non-finite values, or too few transitions for the split."""


@dataclass
class Transitions:
    """A data set of transitions ``(x_t, u_t) -> x_{t+1}``: ``X (N, n)``, ``U (N, m)``, ``Xn (N, n)``."""

    X: Tensor
    U: Tensor
    Xn: Tensor

    def __len__(self) -> int:
        return int(self.X.shape[0])

    def to(self, device: str | torch.device) -> Transitions:
        return Transitions(self.X.to(device), self.U.to(device), self.Xn.to(device))


def train_model(model: DynamicsModel, data: Transitions, cfg: ModelConfig,
                progress: Callable[[int, float, float], None] | None = None, *,
                generator: torch.Generator | None = None, seed: int = 0,
                val_mask: Tensor | None = None) -> dict[str, Any]:
    """Fit ``model`` to ``data``: MSE on standardised deltas ``d~``, Adam, dropout, early stopping.

    ``C = mean || d~ - (F~(x~; Z) + G~(x~; Z) u~) ||^2`` over mini-batches, a fresh mask ``Z`` per row
    (the paper's loss up to the standardisation). A random ``cfg.val_fraction`` is held out; after
    ``cfg.patience`` epochs without a lower held-out loss (deterministic model) training stops and
    the best weights are restored. Calling again on a grown data set warm-starts: the new
    statistics are folded into the weights (:meth:`DynamicsModel.set_normalisation`), so training
    continues from the previous function (Adam's moments start afresh: they belonged to the old
    coordinates). ``progress(epoch, train_loss, val_loss)`` after each epoch.

    ``val_mask (N,) bool`` fixes the held-out set instead (used when it holds at least ``cfg.min_val``
    transitions and leaves some for training). The loop passes a split that is stable across
    cycles: with a warm start, a fresh random split would hold out transitions the model was already
    fitted to, and early stopping on them fires after a few epochs (measured on Baxter: best epoch 3
    of 23 in cycle 2, with the new runs' one-step error still 2.5x that of the old data).

    Randomness (the split, the batches, the masks) comes from ``generator``, or a fresh one seeded
    with ``seed``. Raises :class:`TransitionsError` on unusable data and :class:`ModelDivergedError`
    on a non-finite loss (best weights restored first).
    """
    X, U, Xn = data.X, data.U, data.Xn
    N = len(data)
    if X.shape != Xn.shape or X.shape[0] != U.shape[0] or X.shape[-1] != model.n or U.shape[-1] != model.m:
        raise ValueError(f"transitions must be X (N, {model.n}), U (N, {model.m}), Xn (N, {model.n}); got "
                         f"{tuple(X.shape)}, {tuple(U.shape)}, {tuple(Xn.shape)}")
    if not all(bool(torch.isfinite(t).all()) for t in (X, U, Xn)):
        raise TransitionsError("transitions contain NaN or inf values")
    n_val = max(cfg.min_val, round(cfg.val_fraction * N))
    if N - n_val < 2:  # one transition has no spread: the standardisation would divide by NaN
        raise TransitionsError(f"{N} transitions are too few to hold out {n_val} for early stopping and fit "
                               "on at least 2: collect more (n_init_runs, init_steps) or hold out fewer "
                               "(model.min_val, model.val_fraction)")
    gen = generator if generator is not None else torch.Generator().manual_seed(seed)
    t0 = time.perf_counter()
    perm = torch.randperm(N, generator=gen)
    tr, va = perm[n_val:], perm[:n_val]
    if val_mask is not None:
        if val_mask.shape != (N,):
            raise ValueError(f"val_mask must have shape ({N},), got {tuple(val_mask.shape)}")
        held = int(val_mask.sum())
        if held >= cfg.min_val and N - held >= 2:
            side = val_mask.cpu()[perm]
            tr, va = perm[~side], perm[side]
            n_val = held
    model.set_normalisation(X[tr], U[tr], Xn[tr])
    with torch.no_grad():
        target = (Xn - X - model.d_mean) / model.d_std

    def val_loss() -> float:
        with torch.no_grad():
            return float((model.delta_standardised(X[va], U[va]) - target[va]).pow(2).mean())

    opt = torch.optim.Adam(model.parameters(), lr=cfg.lr, weight_decay=cfg.weight_decay)
    best = start = val_loss()
    best_state = copy.deepcopy(model.state_dict())
    best_epoch, bad, stopped = 0, 0, "max_epochs"
    train_curve: list[float] = []
    val_curve: list[float] = []
    for epoch in range(1, cfg.max_epochs + 1):
        order = tr[torch.randperm(len(tr), generator=gen)]
        total = 0.0
        for lo in range(0, len(order), cfg.batch_size):
            idx = order[lo:lo + cfg.batch_size]
            masks = model.sample_masks(len(idx), gen)
            loss = (model.delta_standardised(X[idx], U[idx], masks) - target[idx]).pow(2).mean()
            if not torch.isfinite(loss):
                model.load_state_dict(best_state)
                raise ModelDivergedError(epoch, best)
            opt.zero_grad(set_to_none=True)
            loss.backward()
            opt.step()
            total += float(loss.detach()) * len(idx)
        v = val_loss()
        if not math.isfinite(v):
            model.load_state_dict(best_state)
            raise ModelDivergedError(epoch, best)
        train_curve.append(total / len(order))
        val_curve.append(v)
        if progress is not None:
            progress(epoch, train_curve[-1], v)
        if v < best:
            best, best_epoch, bad = v, epoch, 0
            best_state = copy.deepcopy(model.state_dict())
        else:
            bad += 1
            if bad >= cfg.patience:
                stopped = "patience"
                break
    model.load_state_dict(best_state)
    return {"epochs": len(val_curve), "best_epoch": best_epoch, "val_loss": best, "val_loss_start": start,
            "train_curve": train_curve, "val_curve": val_curve, "n_train": len(tr), "n_val": n_val,
            "stopped": stopped, "seconds": time.perf_counter() - t0}
