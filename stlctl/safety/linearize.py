"""The barrier signals ``s = h(x)`` and their Jacobian ``J = ds/dx`` for the CBF filter.

``h`` stacks only the signal components the barriers read (``Barrier.variables``), in a fixed order
``vars_``; each signal map of the robot runs once per call, on a batch. Per filter step we need
``h(x_t)`` (the real state, for ``b_j(x_t)``), ``h(x̄')`` and ``J(x̄')`` at the nominal next state.

Two ways to get ``J``:

* ``central``: central differences ``J[:, i] = (h(x̄' + h_i e_i) - h(x̄' - h_i e_i)) / (2 h_i)`` in
  float64, for the ``c`` state components the signals read at all (found once, see
  ``_dependent_columns``; the other columns of ``J`` are exactly zero). All ``2c + 2`` points go
  through the signal maps in *one* batched forward pass, so the cost is one small-batch forward
  (~0.3 ms for Baxter's forward kinematics against ~2 ms for ``jacrev``: torch's per-op overhead,
  not arithmetic, dominates at these sizes). The truncation error is ``O(h^2 h''')`` ~ 1e-10 and
  the rounding error ``eps / h`` ~ 1e-11 for ``h`` = 1e-5.
* ``autograd``: ``torch.func.jacrev`` through the maps (exact; slower).

The signal maps must be pure torch and accept float64 batches ``(B, n)`` (the robot contract).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch

Var = tuple[str, int]


class SignalStack:
    """``h(x) = [signal_name(x)[component] for (signal_name, component) in vars_]``: values only."""

    def __init__(self, robot, vars_: Sequence[Var]) -> None:
        self.vars = tuple(vars_)
        self.n = int(robot.n_state)
        missing = sorted({name for name, _ in self.vars} - set(robot.signals))
        if missing:
            raise ValueError(f"barriers use signal(s) {', '.join(missing)} that robot {robot.name!r} "
                             f"does not define (signals: {', '.join(robot.signals)})")
        # One gather per signal: (fn, component index tensor, positions in the stacked output).
        names = list(dict.fromkeys(name for name, _ in self.vars))
        self._parts = []
        for name in names:
            pos = [k for k, (nm, _) in enumerate(self.vars) if nm == name]
            comps = [self.vars[k][1] for k in pos]
            dim = robot.signals[name].dim
            if any(not 0 <= c < dim for c in comps):
                raise ValueError(f"signal {name!r} has {dim} component(s), a barrier reads {max(comps)}")
            self._parts.append((robot.signals[name].fn, torch.tensor(comps, dtype=torch.long), pos))
        self._order = torch.tensor([p for _, _, pos in self._parts for p in pos], dtype=torch.long)
        self._inverse = torch.argsort(self._order)
        self._identity = bool((self._order == torch.arange(len(self.vars))).all())

    @property
    def k(self) -> int:
        return len(self.vars)

    def h(self, X: torch.Tensor) -> torch.Tensor:
        """Stacked barrier signals for a state batch ``(..., n)`` -> ``(..., K)``; differentiable."""
        cols = [fn(X).index_select(-1, comps) for fn, comps, _ in self._parts]
        out = cols[0] if len(cols) == 1 else torch.cat(cols, dim=-1)
        return out if self._identity else out.index_select(-1, self._inverse)

    def values(self, x: np.ndarray) -> np.ndarray:
        """``h(x)`` for one state ``(n,)`` -> ``(K,)``."""
        with torch.no_grad():
            return self.h(torch.from_numpy(np.asarray(x, dtype=np.float64))[None]).numpy()[0]


class SignalLinearizer(SignalStack):
    """:class:`SignalStack` with the Jacobian ``J = dh/dx`` (see the module docstring)."""

    def __init__(self, robot, vars_: Sequence[Var], method: str = "central", step: float = 1e-5) -> None:
        super().__init__(robot, vars_)
        self.method, self.step = method, float(step)
        self.cols = self._dependent_columns()
        self._eye = np.eye(self.n)[self.cols]
        self._jacrev = torch.func.jacrev(self._h_single, has_aux=True)

    def _dependent_columns(self, trials: int = 8, seed: int = 0) -> np.ndarray:
        """State components the signals read at all, found by replacing one component at a time.

        Column ``i`` is taken as unused only if replacing ``x_i`` by an unrelated random value leaves
        ``h`` bit-for-bit unchanged on ``trials`` random states drawn wide (std 2): structural, not
        local, independence (a clamp or a ReLU saturated at one point does not fool it). Unused
        columns of ``J`` are exactly zero and are not perturbed (Baxter's tool point reads only the 7
        joint angles: 16 instead of 30 rows per forward pass).
        """
        rng = np.random.default_rng(seed)
        X = rng.normal(0.0, 2.0, (trials, self.n))
        with torch.no_grad():
            base = self.h(torch.from_numpy(X))
            dep = []
            for i in range(self.n):
                X2 = X.copy()
                X2[:, i] = rng.normal(0.0, 2.0, trials)
                dep.append(not torch.equal(self.h(torch.from_numpy(X2)), base))
        return np.flatnonzero(dep)

    def _h_single(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        y = self.h(x.unsqueeze(0)).squeeze(0)
        return y, y.detach()

    def __call__(self, x_now: np.ndarray, x_next: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(h(x_now) (K,), h(x_next) (K,), J (K, n) = dh/dx at x_next)``."""
        if self.method == "autograd":
            jac, s_next = self._jacrev(torch.from_numpy(np.array(x_next, dtype=np.float64)))
            return self.values(x_now), s_next.numpy(), jac.numpy()
        c = len(self.cols)
        hv = self.step * np.maximum(1.0, np.abs(x_next[self.cols]))
        X = np.empty((2 * c + 2, self.n))
        X[0], X[1] = x_next, x_now
        X[2:c + 2] = x_next + self._eye * hv[:, None]
        X[c + 2:] = x_next - self._eye * hv[:, None]
        with torch.no_grad():
            H = self.h(torch.from_numpy(X)).numpy()
        J = np.zeros((self.k, self.n))
        J[:, self.cols] = (H[2:c + 2] - H[c + 2:]).T / (2.0 * hv)
        return H[1], H[0], J
