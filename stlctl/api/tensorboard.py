"""``stlctl train --tensorboard``: the learning curves and the evaluation as TensorBoard scalars.

Needs the ``tb`` extra (``pip install 'stlctl[tb]'``, the ``tensorboard`` package; the writer is
torch's ``SummaryWriter``). After each cycle's evaluation, ``RUN/tensorboard/`` gets the same
curves as ``metrics.jsonl`` and the learning-curve PNG: ``model/train_loss`` and
``model/val_loss`` per epoch and ``policy/objective`` per iteration (one series per cycle,
``cycle1/...``), and ``eval/<mode>/success_rate``, ``unsafe_rate``, ``mean_robustness`` per cycle.
View with ``tensorboard --logdir RUN/tensorboard``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from stlctl.errors import UserError


def writer(run_dir: Path) -> Any:
    """A ``SummaryWriter`` on ``run_dir/tensorboard``, or a UserError saying how to install it."""
    try:
        from torch.utils.tensorboard import SummaryWriter
    except ImportError:
        raise UserError("--tensorboard needs the tensorboard package: pip install 'stlctl[tb]'") from None
    return SummaryWriter(log_dir=str(Path(run_dir) / "tensorboard"))


def write_cycle(w: Any, run: Any, rec: Any) -> None:
    """Cycle ``rec.cycle``'s curves (from ``metrics.jsonl``) and evaluation (``rec``: a ``CycleEval``)."""
    from stlctl.loop.curves import curves_of

    k = rec.cycle
    model, policy = curves_of(run, k)
    for key in ("train_loss", "val_loss"):
        for i, y in enumerate(model.get(key, []), 1):
            if y is not None:
                w.add_scalar(f"cycle{k}/model/{key}", y, i)
    for i, y in enumerate(policy.get("objective", []), 1):
        if y is not None:
            w.add_scalar(f"cycle{k}/policy/objective", y, i)
    for mode, stats in rec.modes.items():
        for key in ("success_rate", "unsafe_rate", "mean_robustness"):
            w.add_scalar(f"eval/{mode}/{key}", getattr(stats, key), k)
    w.flush()
