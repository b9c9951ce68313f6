"""The states a user's system returns (``reset``, ``step``, ``sample_initial_state``), as stlctl takes them.

Whatever the class returns (a numpy array of any dtype, a list, a torch tensor that may require grad)
becomes a new float64 array of shape ``(n,)``, all finite, or :class:`BadState` says what it was
instead, in words a user can act on: ``None`` (a ``step`` without ``return``), a gymnasium-style
``(obs, info)`` tuple, a wrong shape, a NaN.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
import torch


class BadState(ValueError):
    """Not a state of the descriptor's size; the message continues "<call> ..." (``step returned ...``)."""


def as_state(value: Any, names: Sequence[str]) -> np.ndarray:
    """``value`` as a new float64 array ``(n,)`` (a copy: a class that updates its state in place and
    returns it would otherwise make every recorded state the last one)."""
    n, listed = len(names), ", ".join(names)
    if value is None:
        raise BadState(f"returned None, not the state ({n} number{'s' * (n != 1)}: {listed}); is a return missing?")
    try:
        if isinstance(value, torch.Tensor):  # a torch simulation's state, maybe requiring grad: its values
            value = value.detach().cpu().to(torch.complex128 if value.is_complex() else torch.float64).numpy()
        if np.iscomplexobj(value):  # numpy would drop the imaginary part silently
            raise TypeError("complex numbers")
        x = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        hint = _tuple_hint(value, n)
        raise BadState(f"returned a {type(value).__name__} of {len(value)} items, not the state{hint}" if hint else
                       f"returned {type(value).__name__}, not an array of {n} numbers ({exc})") from None
    if x.shape != (n,):
        raise BadState(f"returned shape {x.shape}, but the descriptor's state has {n} "
                       f"entr{'y' if n == 1 else 'ies'} ({listed}){_tuple_hint(value, n)}")
    if not np.all(np.isfinite(x)):
        raise BadState(f"returned a non-finite state {x.tolist()}")
    return x


def _tuple_hint(value: Any, n: int) -> str:
    """For a tuple or list whose first item is a state (gymnasium's ``(obs, info)``, ``(obs, reward, ...)``)."""
    if not isinstance(value, tuple | list) or len(value) < 2:
        return ""
    try:
        first = np.asarray(value[0].detach() if isinstance(value[0], torch.Tensor) else value[0], dtype=np.float64)
    except (TypeError, ValueError, RuntimeError):
        return ""
    if first.shape != (n,):
        return ""
    return ("; its first item is one: return the state alone, not a tuple such as gymnasium's (obs, info) or "
            "(obs, reward, terminated, truncated, info)")
