"""The Boolean verdict of a formula: where robustness 0 is decided by the comparison itself.

The sign of the classical robustness decides every trace except those where it is exactly 0 (a
signal touching a threshold). There the comparison decides: ``>=``, ``<=`` and ``in`` a (closed)
region hold at equality, ``>``, ``<`` and ``not in`` do not. This evaluates the formula on Boolean
traces: each atom's truth from its classical value, then and/or/not/F/G/U as Boolean operators,
in the engine's valid mode (``rho(phi, t)`` for ``t = 0 .. T - hrz(phi)``).
"""

from __future__ import annotations

import dataclasses

import torch
from torch import Tensor

from stlctl.spec import ast


def verdict(formula: ast.Formula, signals: dict[str, Tensor], rho: Tensor, strict_until: bool = False) -> Tensor:
    """``(B,)`` bool: does each trace satisfy ``formula`` at t = 0? ``rho``: its classical robustness."""
    if bool((rho != 0).all()):
        return rho > 0
    T1 = next(iter(signals.values())).shape[1]
    return _Bool(signals, strict_until).ev(formula, T1 - ast.horizon(formula))[:, 0] if signals else rho > 0


class _Bool:
    def __init__(self, signals: dict[str, Tensor], strict_until: bool) -> None:
        self.signals, self.strict = signals, strict_until
        self.T1 = next(iter(signals.values())).shape[1]

    def _values(self, f: ast.Formula) -> Tensor:
        """The atom's classical value over every step ``(B, T+1)``."""
        from stlctl.spec.robustness import compile_formula

        return compile_formula(f, "classical").traces(self.signals)["root"]

    def ev(self, f: ast.Formula, n: int) -> Tensor:
        """Truth at ``t = 0 .. n-1``: ``(B, n)`` bool."""
        if isinstance(f, ast.BoolConst):
            B = next(iter(self.signals.values())).shape[0]
            return torch.full((B, n), bool(f.value))
        if isinstance(f, ast.Predicate):
            v = self._values(f)[:, :n]
            return v > 0 if getattr(f, "op", ">=") in (">", "<") else v >= 0
        if isinstance(f, ast.InRegion):
            inside = self._values(dataclasses.replace(f, negated=False))[:, :n] >= 0  # closed region
            return ~inside if f.negated else inside
        if isinstance(f, ast.Not):
            return ~self.ev(f.child, n)
        if isinstance(f, ast.And | ast.Or):
            parts = torch.stack([self.ev(c, n) for c in f.children])
            return parts.all(0) if isinstance(f, ast.And) else parts.any(0)
        if isinstance(f, ast.Implies):
            return ~self.ev(f.lhs, n) | self.ev(f.rhs, n)
        if isinstance(f, ast.Eventually | ast.Always):
            c = self.ev(f.child, n + f.b)
            win = torch.stack([c[:, k:k + n] for k in range(f.a, f.b + 1)])
            return win.any(0) if isinstance(f, ast.Eventually) else win.all(0)
        if isinstance(f, ast.Until):
            lhs, rhs = self.ev(f.lhs, n + f.b), self.ev(f.rhs, n + f.b)
            out = torch.zeros_like(lhs[:, :n])
            for k in range(f.a, f.b + 1):
                stop = k if self.strict else k + 1
                hold = torch.stack([lhs[:, j:j + n] for j in range(stop)]).all(0) if stop else torch.ones_like(out)
                out |= rhs[:, k:k + n] & hold
            return out
        raise TypeError(f"no Boolean semantics for {type(f).__name__}")

