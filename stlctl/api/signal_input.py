"""Signals as users hand them to :class:`stlctl.api.spec_api.Spec`: numpy, lists or torch -> checked tensors.

The errors of the spec API live here too, so that the conversion can raise them.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stlctl.errors import UserError

__all__ = ["SignalShapeError", "ArgumentTypeError"]


class SignalShapeError(UserError, ValueError):
    """Signals given to :meth:`Spec.robustness` do not fit the spec (names, shapes, kinds)."""


class ArgumentTypeError(UserError, TypeError):
    """An API function was given an argument of the wrong type (``load_spec(3)``)."""


def _width(value: Any) -> int | None:
    """The last dimension of an array-like, or None (a scalar, or something that is not an array)."""
    try:
        shape = np.shape(value) if not hasattr(value, "shape") else tuple(value.shape)
    except ValueError:  # a ragged list: _as_tensor says so
        return None
    return int(shape[-1]) if len(shape) >= 2 else None


def _as_tensor(name: str, value: Any) -> Any:
    """A signal given as numpy, a list or a torch tensor -> a float torch tensor of finite numbers."""
    import torch

    if isinstance(value, torch.Tensor):
        x = value
    else:
        try:  # strings, ragged lists and objects are not numbers: say so, not numpy's own words
            arr = np.asarray(value)
            if value is None or arr.dtype.kind not in "biufO":
                raise TypeError(f"dtype {arr.dtype}")
            x = torch.as_tensor(arr.astype(np.float64))
        except (TypeError, ValueError) as exc:
            raise SignalShapeError(f"signal {name!r}: expected an array of real numbers, got "
                                   f"{type(value).__name__} ({exc})") from None
    if x.is_complex():
        raise SignalShapeError(f"signal {name!r}: expected real numbers, got {x.dtype}")
    if not x.is_floating_point():
        x = x.double()
    if not bool(torch.isfinite(x.detach()).all()):  # NaN in, NaN out would pass for a verdict
        raise SignalShapeError(f"signal {name!r} holds NaN or infinite values")
    return x


def as_batch(name: str, value: Any, d: int, hint: str = "") -> tuple[Any, bool]:
    """Signal ``name`` of ``d`` components as a tensor ``(B, T, d)`` and whether it came unbatched.

    ``hint`` ends a shape error (e.g. that the robot's states would do too)."""
    x = _as_tensor(name, value)
    shape = tuple(x.shape)
    forms = "(T,), (T, 1) or (B, T, 1)" if d == 1 else f"(T, {d}) or (B, T, {d})"
    if x.ndim not in (1, 2, 3) or (x.ndim == 1 and d != 1):  # a 1-D array is a scalar signal over time
        raise SignalShapeError(f"signal {name!r} has {d} component(s): expected shape {forms}, got {shape}{hint}")
    if x.ndim == 1:
        x = x[:, None]
    if x.shape[-1] != d:
        raise SignalShapeError(f"signal {name!r} has {d} component(s) in the spec, the array has "
                               f"{x.shape[-1]} (shape {shape}); expected {forms}{hint}")
    return (x[None], True) if x.ndim == 2 else (x, False)


def flag(name: str, value: Any) -> bool:
    """A documented True/False argument; anything else is refused, so that ``filter=None`` or
    ``strict_until="no"`` (truthy) cannot quietly pick the other behaviour."""
    if not isinstance(value, bool | np.bool_):
        raise ArgumentTypeError(f"{name} must be True or False, got {value!r:.60}")
    return bool(value)
