"""Typed settings of the learners (model, policy, policy improvement), declared with
:func:`stlctl.settings.setting`: each field has a default, a one-line help and, where a value can
be out of range, a check. Defaults are the paper's Baxter column unless a field says why not.
Overrides, validation and the listing are :mod:`stlctl.settings`'s job.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

from stlctl.settings import at_least, between, positive, setting, validate


@dataclass(frozen=True)
class ModelConfig:
    """Dynamics model ``x' = x + F(x) + G(x) u`` and its training (paper Sec. IV-A, Alg. 1)."""

    REMOVED: ClassVar[dict[str, str]] = {
        "n_samples": "it had no effect; the filter's dropout samples are cbf.n_z",
        "seed": "it had no effect; the loop seeds model training from the run's seed"}

    hidden: tuple[int, ...] = setting((128, 128), "hidden layer widths of each MLP (F and G); paper: 2 x 128",
                                      lambda v: None if v and all(int(w) >= 1 for w in v) else
                                      f"expected one or more widths >= 1, got {v!r}")
    dropout: float = setting(0.05, "dropout probability p_d of the hidden layers; paper: 0.05",
                            between(0.0, 1.0, open_hi=True))
    lr: float = setting(1e-3, "Adam learning rate; authors' code: 1e-3", positive)
    weight_decay: float = setting(0.0, "Adam weight decay (L2); the authors use none", at_least(0))
    batch_size: int = setting(128, "mini-batch size; authors' code: 32, whose held-out error is 6% lower but which "
                                  "takes 4x as long (benchmarks/learning.py)", at_least(1))
    max_epochs: int = setting(300, "upper bound on epochs over the training split; authors' code: 200",
                              at_least(1))
    patience: int = setting(50, "stop after this many epochs without a better held-out loss (Baxter, seed 1, first "
                           "data, same split: median one-step joint error 0.012 rad with 20, 0.010 with 50)",
                            at_least(1))
    val_fraction: float = setting(0.15, "share of transitions held out for early stopping (0.1-0.2)",
                                  between(0.0, 1.0, open_hi=True))
    min_val: int = setting(8, "at least this many held-out transitions, whatever val_fraction says",
                           at_least(1))

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class PolicyConfig:
    """LSTM policy ``u_t = pi(x_0..x_t)`` (paper Sec. IV-B)."""

    layers: int = setting(3, "LSTM layers; paper: 3 (authors' fire-fighting code: 2)", at_least(1))
    width: int = setting(64, "LSTM hidden units per layer; paper: 64", at_least(1))
    head_gain: float = setting(0.1, "scale of the initial output-layer weights: starts near the box centre, "
                               "tanh unsaturated")
    min_std: float = setting(1e-2, "floor on the input standardisation std (states that never vary in the data)",
                             positive)

    def __post_init__(self) -> None:
        validate(self)


@dataclass(frozen=True)
class ImproveConfig:
    """Policy improvement through the learned model (paper Alg. 2)."""

    REMOVED: ClassVar[dict[str, str]] = {"seed": "it had no effect; the loop seeds policy improvement from "
                                                 "the run's seed"}

    n_rollouts: int = setting(200, "M: rollouts (initial states x mask sets) per gradient step; paper: 200",
                              at_least(1))
    lr: float = setting(5e-3, "Adam learning rate; authors' code: 0.005", positive)
    grad_clip: float = setting(1.0, "clip the policy gradient's global norm to this (0 = off); typical norms are "
                               "2-10, and 1 beat 10 and off on the point mass (4/4 seeds vs 1/2 within 400 steps)",
                               at_least(0))
    nu: float = setting(3.0, "sharpness of the sound (Varnai-Dimarogonas) robustness; authors' scale: 3",
                        positive)
    max_iterations: int = setting(2000, "hard cap on gradient steps", at_least(1))
    min_iterations: int = setting(50, "never stop on a plateau before this many steps", at_least(0))
    ema: float = setting(0.95, "smoothing of the objective for the plateau rule (EMA weight of the past)",
                         between(0.0, 1.0, open_hi=True))
    patience: int = setting(150, "stop when the smoothed objective has not improved for this many steps "
                            "(authors: 40 on the raw objective, which stops too early)", at_least(1))
    min_delta: float = setting(1e-4, "an improvement of the smoothed objective smaller than this does not count")
    val_size: int = setting(200, "fixed validation rollouts (fixed x0 and masks) for keeping the best policy",
                            at_least(1))
    val_every: int = setting(10, "evaluate the validation batch every this many steps", at_least(1))
    success_tolerance: float = setting(0.02, "keep the highest mean robustness among policies whose validation "
                                        "success is within this of the best seen", at_least(0))

    def __post_init__(self) -> None:
        validate(self)
