"""Learning curves of a cycle: per-epoch model loss and per-iteration policy objective.

They go three places: ``metrics.jsonl`` (events ``model_curve`` and ``policy_curve``, one line per
cycle with the whole curve), ``plots/cycleNNN_learning.png`` (both curves, written after the
policy step) and, with ``--tensorboard``, TensorBoard scalars (see :mod:`stlctl.loop.tb`).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stlctl.atomic import atomic_write_bytes


def log_model_curve(run: Any, k: int, stats: dict[str, Any]) -> None:
    """``model_curve``: training loss and held-out loss per epoch (standardised MSE)."""
    run.log("model_curve", cycle=k, train_loss=list(stats.get("train_curve", [])),
            val_loss=list(stats.get("val_curve", [])))


def log_policy_curve(run: Any, k: int, curves: dict[str, list[float]]) -> None:
    """``policy_curve``: the objective (smooth robustness under the model) per iteration, and the
    held-out objective at each validation."""
    run.log("policy_curve", cycle=k, objective=list(curves.get("objective", [])),
            val_objective=list(curves.get("val_curve", [])))


def curves_of(run: Any, k: int) -> tuple[dict[str, Any], dict[str, Any]]:
    """The last ``model_curve`` and ``policy_curve`` events of cycle ``k`` (empty dicts if none)."""
    model: dict[str, Any] = {}
    policy: dict[str, Any] = {}
    for m in run.metrics():
        if m.get("cycle") != k:
            continue
        if m.get("event") == "model_curve":
            model = m
        elif m.get("event") == "policy_curve":
            policy = m
    return model, policy


def _legend_or_note(ax: Any, note: str) -> None:
    """A legend when the panel has curves; else a note (matplotlib warns on an empty legend, and
    ``stlctl train`` would print that warning in the middle of its progress)."""
    if ax.get_lines():
        ax.legend()
    else:
        ax.text(0.5, 0.5, note, ha="center", va="center", transform=ax.transAxes, color="0.4")


def plot_learning(run: Any, k: int, path: Path) -> Path | None:
    """``path``: model loss per epoch (log scale) beside the policy objective per iteration."""
    model, policy = curves_of(run, k)
    if not model and not policy:
        return None
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (a, b) = plt.subplots(1, 2, figsize=(10, 3.6))
    for key, label in (("train_loss", "training"), ("val_loss", "held-out")):
        ys = [y for y in model.get(key, []) if y is not None]
        if ys:
            a.plot(range(1, len(ys) + 1), ys, label=label)
    a.set(xlabel="epoch", ylabel="model loss (standardised MSE)", title=f"cycle {k}: model")
    if model.get("train_loss"):
        a.set_yscale("log")
    _legend_or_note(a, "no model curve recorded for this cycle")
    obj = [y for y in policy.get("objective", []) if y is not None]
    if obj:
        b.plot(range(1, len(obj) + 1), obj, label="objective (batch)")
    b.set(xlabel="iteration", ylabel="smooth robustness under the model", title=f"cycle {k}: policy")
    _legend_or_note(b, "no policy curve recorded for this cycle")
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100)
    plt.close(fig)
    atomic_write_bytes(path, buf.getvalue())
    return path
