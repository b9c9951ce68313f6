"""The Boolean verdict of a formula on signals: satisfied or not, decided exactly at robustness 0.

The sign of the robustness decides satisfaction everywhere except on the boundary, where it is 0:
``G (x >= 0.5)`` on a trace whose minimum is exactly 0.5 holds (a non-strict comparison holds at
equality), while its negation does not, yet both have robustness 0. :func:`satisfied` evaluates
the Boolean semantics instead: every atom is +1 (holds) or -1 (fails), then exact min/max
through the same compiled operator tree (``semantics.Boolean``). ``>=``, ``<=`` and ``in`` hold at
equality; ``>``, ``<`` and ``not in`` do not; an atom whose value is NaN fails.
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch import Tensor

from stlctl.spec import ast
from stlctl.spec.robustness import Robustness


def compile_verdict(formula: ast.Formula, strict_until: bool = False) -> Robustness:
    """A compiled Boolean evaluator: ``ev(signals) > 0`` is the verdict of each batch row."""
    return Robustness(formula, "boolean", strict_until=strict_until)


def satisfied(formula: ast.Formula, signals: Mapping[str, Tensor], strict_until: bool = False) -> Tensor:
    """Boolean satisfaction at t = 0 of every batch row, shape ``(B,)`` bool.

    ``signals`` as :class:`~stlctl.spec.robustness.Robustness` takes them: ``{name: (B, T+1, d)}``.
    """
    with torch.no_grad():
        return compile_verdict(formula, strict_until)(signals) > 0
