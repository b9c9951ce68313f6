"""Save and load models and policies as self-describing checkpoints.

A checkpoint is a plain dict that ``torch.load(path, weights_only=True)`` accepts::

    {"format": 1, "kind": "DynamicsModel" | "LSTMPolicy", "args": {constructor arguments},
     "state_dict": {...}, "versions": {"stlctl": ..., "torch": ...}, "meta": {...}}

so a file can be rebuilt without knowing in advance what it holds, and a file written by an
incompatible stlctl is refused with a message that says so. Writes are atomic (temp + rename).
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import torch
from torch import nn

import stlctl
from stlctl.atomic import atomic_save_torch
from stlctl.errors import UserError
from stlctl.learn.dynamics import DynamicsModel
from stlctl.learn.policy import LSTMPolicy

FORMAT = 1


class CheckpointError(UserError, ValueError):
    """A checkpoint file is missing, unreadable, of another kind, or from an incompatible version."""


def to_checkpoint(module: nn.Module, meta: dict[str, Any] | None = None) -> dict[str, Any]:
    """The checkpoint dict of a :class:`DynamicsModel` or :class:`LSTMPolicy`."""
    if isinstance(module, DynamicsModel):
        args: dict[str, Any] = {"n_state": module.n, "n_control": module.m, "hidden": list(module.hidden_sizes),
                                "dropout": module.p, "sincos_pairs": [list(p) for p in module.sincos_pairs]}
    elif isinstance(module, LSTMPolicy):
        args = {"n_state": module.n, "n_control": module.m, "u_low": module.u_low.tolist(),
                "u_high": module.u_high.tolist(), "layers": module.layers, "width": module.width}
    else:
        raise TypeError(f"cannot checkpoint a {type(module).__name__}")
    return {"format": FORMAT, "kind": type(module).__name__, "args": args,
            "state_dict": {k: v.detach().cpu().clone() for k, v in module.state_dict().items()},
            "versions": {"stlctl": str(stlctl.__version__), "torch": str(torch.__version__)}, "meta": dict(meta or {})}


def from_checkpoint(ckpt: dict[str, Any], kind: str | None = None) -> nn.Module:
    """Rebuild the module a checkpoint dict describes (``kind`` checks what it must be)."""
    if not isinstance(ckpt, dict) or "format" not in ckpt or "kind" not in ckpt:
        raise CheckpointError("not an stlctl checkpoint")
    if ckpt["format"] != FORMAT:
        made = ckpt.get("versions", {}).get("stlctl", "?")
        raise CheckpointError(f"checkpoint format {ckpt['format']} (written by stlctl {made}) is not "
                              f"supported by stlctl {stlctl.__version__} (format {FORMAT})")
    if kind is not None and ckpt["kind"] != kind:
        raise CheckpointError(f"expected a {kind} checkpoint, got a {ckpt['kind']}")
    args = dict(ckpt["args"])
    if ckpt["kind"] == "DynamicsModel":
        args["sincos_pairs"] = [tuple(p) for p in args.get("sincos_pairs", [])]
        module: nn.Module = DynamicsModel(**args)
    elif ckpt["kind"] == "LSTMPolicy":
        module = LSTMPolicy(**args)
    else:
        raise CheckpointError(f"unknown checkpoint kind {ckpt['kind']!r}")
    try:
        module.load_state_dict(ckpt["state_dict"])
    except RuntimeError as exc:
        raise CheckpointError(f"checkpoint weights do not fit its own description: {exc}") from None
    return module


def save(module: nn.Module, path: str | Path, meta: dict[str, Any] | None = None) -> Path:
    """Write ``module``'s checkpoint to ``path`` atomically; returns the path."""
    path = Path(path)
    atomic_save_torch(path, to_checkpoint(module, meta))
    return path


def load(path: str | Path, kind: str | None = None) -> nn.Module:
    """Read a checkpoint written by :func:`save` (``weights_only=True``: no code is executed)."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"no such checkpoint: {path}")
    try:
        ckpt = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # a truncated or foreign file: say so instead of a pickle traceback
        raise CheckpointError(f"cannot read checkpoint {path}: {_why(exc)}") from None
    return from_checkpoint(ckpt, kind)


def _why(exc: Exception) -> str:
    """torch's reason, without its advice to retry with ``weights_only=False`` (that would run the
    file's code: never for a checkpoint that stlctl did not write)."""
    text = str(exc)
    if "weights_only" in text:
        return ("it holds objects other than tensors and plain data; stlctl loads only those (never code "
                "from a file), so it was not written by stlctl, or it was altered")
    return text.splitlines()[0] if text else type(exc).__name__


def load_model(path: str | Path) -> DynamicsModel:
    model = load(path, "DynamicsModel")
    assert isinstance(model, DynamicsModel)
    return model


def load_policy(path: str | Path) -> LSTMPolicy:
    policy = load(path, "LSTMPolicy")
    assert isinstance(policy, LSTMPolicy)
    return policy
