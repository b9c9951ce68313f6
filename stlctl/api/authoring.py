"""Spec authoring aid: conjuncts that are already false at t = 0 from some of the robot's starts.

A spec written against the wrong start region (a goal box that the start region overlaps, a
height limit the arm's rest pose breaks) otherwise just trains to a low success rate with no
hint why. ``stlctl check SPEC --robot R`` samples ``n`` initial states from the robot's initial
set and, for each top-level conjunct of ``task`` and ``safety`` whose truth at t = 0 depends on
the first sample alone, reports the share of starts from which it is already violated:

* a conjunct without temporal operators (``p.x >= 0``): its predicate at ``x_0``;
* ``G[0, b] phi`` with ``phi`` free of temporal operators: ``phi`` at ``x_0``.

Other conjuncts (``F[...]``, ``G[a, b]`` with ``a > 0``, ``U``) can still be met later and are
not judged. Non-strict comparisons hold at equality (:mod:`stlctl.spec.verdict`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from stlctl.spec import ast


@dataclass(frozen=True)
class StartViolation:
    """``part`` (task or safety) conjunct ``text`` is false at t = 0 from ``fraction`` of ``starts``."""

    part: str
    text: str
    fraction: float
    starts: int

    def message(self) -> str:
        pct = 100.0 * self.fraction
        share = f"{pct:.0f}%" if pct >= 1 else f"{pct:.2g}%"
        return f"{self.text} is violated at t = 0 from {share} of initial states ({self.part})"


def _temporal_free(f: ast.Formula) -> bool:
    if isinstance(f, ast.Eventually | ast.Always | ast.Until):
        return False
    kids = getattr(f, "children", None) or [getattr(f, k) for k in ("child", "lhs", "rhs") if hasattr(f, k)]
    return all(_temporal_free(k) for k in kids if isinstance(k, ast.Formula))


def _conjuncts(f: ast.Formula | None) -> list[ast.Formula]:
    if f is None:
        return []
    if isinstance(f, ast.And):
        return [c for k in f.children for c in _conjuncts(k)]
    return [f]


def at_start(f: ast.Formula) -> ast.Formula | None:
    """The part of conjunct ``f`` that must hold at the first sample, if its truth there is fixed."""
    if _temporal_free(f):
        return f
    if isinstance(f, ast.Always) and f.a == 0 and _temporal_free(f.child):
        return f.child
    return None


def conjunct_text(f: ast.Formula, dt: float | None) -> str:
    """``G[0, 6s] (p.z <= 0.25)``: the conjunct with its interval in seconds when ``dt`` is known."""
    from stlctl.spec.pretty import formula_text

    if isinstance(f, ast.Always | ast.Eventually) and dt:
        def sec(k: int) -> str:
            return "0" if k == 0 else f"{k * dt:.4g}s"

        op = "G" if isinstance(f, ast.Always) else "F"
        return f"{op}[{sec(f.a)}, {sec(f.b)}] ({formula_text(f.child)})"
    return formula_text(f)


def sample_starts(robot: Any, n: int = 1000, seed: int = 0) -> np.ndarray:
    """``n`` initial states ``(n, n_state)`` from the robot's own initial-state distribution."""
    system = robot.make_system()
    try:
        rng = np.random.default_rng(seed)
        return np.stack([np.asarray(system.sample_initial_state(rng), dtype=np.float64) for _ in range(n)])
    finally:
        system.close()


def start_violations(spec: Any, robot: Any, n: int = 1000, seed: int = 0,
                     starts: np.ndarray | None = None) -> list[StartViolation]:
    """Conjuncts of ``spec`` (the engine's :class:`stlctl.spec.Spec`) false at t = 0 from some starts."""
    import torch

    from stlctl.spec.verdict import satisfied

    judged = [(part, c, at_start(c)) for part, f in (("task", spec.task), ("safety", spec.safety))
              for c in _conjuncts(f)]
    judged = [(part, c, phi) for part, c, phi in judged if phi is not None]
    if not judged:
        return []
    x0 = sample_starts(robot, n, seed) if starts is None else np.asarray(starts, dtype=np.float64)
    with torch.no_grad():
        sig = robot.signals_of(torch.as_tensor(x0)[:, None, :])  # (n, 1, d) per signal
        out = []
        for part, c, phi in judged:
            used = {k: sig[k] for k in ast.signals_used(phi)}
            if not used:
                continue
            ok = satisfied(phi, used)
            frac = float((~ok).double().mean())
            if frac > 0:
                out.append(StartViolation(part, conjunct_text(c, spec.dt), frac, len(x0)))
    return out
