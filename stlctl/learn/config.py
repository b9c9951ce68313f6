"""Typed settings of the learners. Defaults are the paper's Baxter column unless a field says why not.

Every field carries a one-line ``help`` in its metadata; :func:`field_help` returns them so the CLI
can turn them into ``--help`` text, and :func:`with_overrides` applies a descriptor's ``train:``
section or command-line options with a clear message for unknown keys or wrong types.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, TypeVar, get_type_hints

C = TypeVar("C")


def _f(default: Any, help: str) -> Any:  # noqa: A002 - "help" is the natural key for --help text
    if isinstance(default, (list, dict, set)):
        raise TypeError("use an immutable default (a tuple)")
    return field(default=default, metadata={"help": help})


@dataclass(frozen=True)
class ModelConfig:
    """Dynamics model ``x' = x + F(x) + G(x) u`` and its training (paper Sec. IV-A, Alg. 1)."""

    hidden: tuple[int, ...] = _f((128, 128), "hidden layer widths of each MLP (F and G); paper: 2 x 128")
    dropout: float = _f(0.05, "dropout probability p_d of the hidden layers; paper: 0.05")
    n_samples: int = _f(20, "dropout samples N_z for the moment-matched covariance; paper: 20")
    lr: float = _f(1e-3, "Adam learning rate; authors' code: 1e-3")
    weight_decay: float = _f(0.0, "Adam weight decay (L2); the authors use none")
    batch_size: int = _f(128, "mini-batch size; authors' code: 32, whose held-out error is 6% lower but which "
                                  "takes 4x as long (benchmarks/learning.py)")
    max_epochs: int = _f(300, "upper bound on epochs over the training split; authors' code: 200")
    patience: int = _f(50, "stop after this many epochs without a better held-out loss (Baxter, seed 1, first "
                           "data, same split: median one-step joint error 0.012 rad with 20, 0.010 with 50)")
    val_fraction: float = _f(0.15, "share of transitions held out for early stopping (0.1-0.2)")
    min_val: int = _f(8, "at least this many held-out transitions, whatever val_fraction says")
    seed: int = _f(0, "seed of the split, the shuffles and the dropout masks when no generator is given")


@dataclass(frozen=True)
class PolicyConfig:
    """LSTM policy ``u_t = pi(x_0..x_t)`` (paper Sec. IV-B)."""

    layers: int = _f(3, "LSTM layers; paper: 3 (authors' fire-fighting code: 2)")
    width: int = _f(64, "LSTM hidden units per layer; paper: 64")
    head_gain: float = _f(0.1, "scale of the initial output-layer weights: starts near the box centre, "
                               "tanh unsaturated")
    min_std: float = _f(1e-2, "floor on the input standardisation std (states that never vary in the data)")


@dataclass(frozen=True)
class ImproveConfig:
    """Policy improvement through the learned model (paper Alg. 2)."""

    n_rollouts: int = _f(200, "M: rollouts (initial states x mask sets) per gradient step; paper: 200")
    lr: float = _f(5e-3, "Adam learning rate; authors' code: 0.005")
    grad_clip: float = _f(1.0, "clip the policy gradient's global norm to this (0 = off); typical norms are "
                               "2-10, and 1 beat 10 and off on the point mass (4/4 seeds vs 1/2 within 400 steps)")
    nu: float = _f(3.0, "sharpness of the sound (Varnai-Dimarogonas) robustness; authors' scale: 3")
    max_iterations: int = _f(2000, "hard cap on gradient steps")
    min_iterations: int = _f(50, "never stop on a plateau before this many steps")
    ema: float = _f(0.95, "smoothing of the objective for the plateau rule (EMA weight of the past)")
    patience: int = _f(150, "stop when the smoothed objective has not improved for this many steps "
                            "(authors: 40 on the raw objective, which stops too early)")
    min_delta: float = _f(1e-4, "an improvement of the smoothed objective smaller than this does not count")
    val_size: int = _f(200, "fixed validation rollouts (fixed x0 and masks) for keeping the best policy")
    val_every: int = _f(10, "evaluate the validation batch every this many steps")
    success_tolerance: float = _f(0.02, "keep the highest mean robustness among policies whose validation "
                                        "success is within this of the best seen")
    seed: int = _f(0, "seed of x0 sampling and masks when no generators are given")


def field_help(cls: type) -> dict[str, str]:
    """``{field name: help text (default ...)}`` for a config class, in declaration order."""
    out = {}
    for f in dataclasses.fields(cls):
        out[f.name] = f"{f.metadata.get('help', '')} (default {f.default!r})"
    return out


def with_overrides(cfg: C, overrides: dict[str, Any] | None, where: str = "") -> C:
    """A copy of ``cfg`` with ``overrides`` applied, each checked against the field's type.

    Ints are accepted for float fields and lists for tuple fields; anything else of the wrong type,
    or an unknown key, raises ``ValueError`` naming the key (prefixed by ``where``).
    """
    if not overrides:
        return cfg
    hints = get_type_hints(type(cfg))
    names = {f.name for f in dataclasses.fields(cfg)}  # type: ignore[arg-type]
    prefix = f"{where}: " if where else ""
    clean: dict[str, Any] = {}
    for key, value in overrides.items():
        if key not in names:
            raise ValueError(f"{prefix}unknown setting {key!r} (known: {', '.join(sorted(names))})")
        clean[key] = _coerce(hints[key], value, f"{prefix}{key}")
    return dataclasses.replace(cfg, **clean)  # type: ignore[type-var]


def _coerce(hint: Any, value: Any, key: str) -> Any:
    text = str(hint)
    if hint is bool:
        if isinstance(value, bool):
            return value
    elif hint is int:
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    elif hint is float:
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            return float(value)
    elif text.startswith("tuple[int"):
        if isinstance(value, (list, tuple)) and all(isinstance(v, int) and not isinstance(v, bool)
                                                     for v in value):
            return tuple(value)
    elif hint is str:
        if isinstance(value, str):
            return value
    else:  # pragma: no cover - every field above has one of these types
        return value
    raise ValueError(f"{key}: expected {getattr(hint, '__name__', text)}, got {value!r}")
