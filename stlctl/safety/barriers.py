"""The safety barriers as one stacked set of rows, and the emergency stop built on them.

Every barrier row ``j`` of a spec (:class:`stlctl.spec.safety.Barrier`) is a polynomial of degree
<= 2 in some signal components, required on the steps ``a_j <= t <= b_j``. Here all rows are
embedded in one stacked signal vector ``s = h(x)`` (the components any row reads, each once)::

    b_j(s) = s' Q_j s + q_j' s + c_j          Q (R, K, K), q (R, K), c (R,)

so one pass through the robot's signal maps gives every row's value. This is the one place that
evaluates barriers on a state: the safety filter (:class:`stlctl.safety.cbf.CBFFilter`) forms its
rows from it, and the *emergency stop* of a run (Alg. 1: "if min(b) <= 0: break") is
:meth:`BarrierRows.stops`: some row required at step ``t`` is ``<= 0`` on the real state ``x_t``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

from stlctl.safety.linearize import SignalStack


def as_numpy(a: object) -> np.ndarray:
    """A float64 numpy array of ``a`` (a torch tensor is detached and moved to the CPU first)."""
    if isinstance(a, torch.Tensor):
        a = a.detach().cpu().numpy()
    return np.asarray(a, dtype=np.float64)


class BarrierRows:
    """The barriers of a spec on one robot: values, required steps, and the emergency stop."""

    def __init__(self, barriers: Sequence, robot) -> None:
        self.barriers = tuple(barriers)
        self.R = len(self.barriers)
        self.a_win = np.array([bar.a for bar in self.barriers], dtype=np.int64)
        self.b_win = np.array([bar.b for bar in self.barriers], dtype=np.int64)
        self.kind = tuple(bar.kind for bar in self.barriers)
        self.vars = list(dict.fromkeys(v for bar in self.barriers for v in bar.variables))
        K = len(self.vars)
        self.Q, self.q, self.c = np.zeros((self.R, K, K)), np.zeros((self.R, K)), np.zeros(self.R)
        for j, bar in enumerate(self.barriers):
            idx = [self.vars.index(v) for v in bar.variables]
            self.Q[j][np.ix_(idx, idx)] = bar.Q
            self.q[j, idx], self.c[j] = bar.q, bar.c
        self.signals = SignalStack(robot, self.vars) if self.R else None

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Every row at one stacked signal vector ``s (K,)``: ``b (R,)`` and ``Q s (R, K)``."""
        Qs = self.Q @ s
        return Qs @ s + self.q @ s + self.c, Qs

    def values(self, x: np.ndarray) -> np.ndarray:
        """``b_j(x)`` of every row on a real state ``x (n,)``."""
        if not self.R:
            return np.zeros(0)
        return self.at(self.signals.values(as_numpy(x)))[0]

    def required(self, t: int) -> np.ndarray:
        """Rows that constrain the state at step ``t``: ``a_j <= t <= b_j``."""
        return (self.a_win <= t) & (t <= self.b_win)

    def violated(self, x: np.ndarray, t: int) -> np.ndarray:
        """Rows required at step ``t`` with ``b_j(x_t) <= 0`` (``(R,)`` bool)."""
        req = self.required(t)
        if not req.any():
            return req
        return req & (self.values(x) <= 0.0)

    def stops(self, x: np.ndarray, t: int) -> bool:
        """The emergency stop: does some row required at step ``t`` have ``b_j(x_t) <= 0``?"""
        return bool(self.violated(x, t).any())
