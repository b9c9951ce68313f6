"""Compiled STL operators: the small modules a :class:`~stlctl.spec.robustness.Robustness` tree is made of.

Each node returns its trace on ``t = 0 .. n-1`` as a ``(B, n)`` tensor, for any ``n`` up to its valid
length ``T+1 - hrz(node)``. A node asks its children only for the steps it reads (``n + b`` for a
window ``[a, b]``); in traces mode (``env.rec`` is a dict) every child is evaluated on its whole
valid range and recorded under its path. The aggregations come from the semantics object
(``semantics.py``), chosen once at compile time, so evaluating does no dispatch on the AST.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn

from stlctl.spec.budget import check_entries, chunked, needs_grad
from stlctl.spec.predicates import Const, Env, Fn


class Node(nn.Module):
    def __init__(self, hrz: int, path: str) -> None:
        super().__init__()
        self.hrz, self.path = hrz, path

    def ev(self, env: Env, n: int) -> Tensor:
        """The trace on t = 0..n-1, shape (B, n); n <= T+1 - hrz."""
        raise NotImplementedError

    def extra_repr(self) -> str:
        return self.path


def _sub(env: Env, node: Node, need: int) -> Tensor:
    """Evaluate a child on the steps its parent reads (recording its full trace in traces mode)."""
    if env.rec is None:
        return node.ev(env, need)
    out = node.ev(env, env.T1 - node.hrz)
    env.rec[node.path] = out
    return out[:, :need]


class Atom(Node):
    """Predicate, region or constant: a closure over the signals, with its constants as buffers."""

    def __init__(self, fn, consts: list[Const], path: str) -> None:
        super().__init__(0, path)
        self.fn = fn
        self.consts = nn.ModuleList(consts)

    def ev(self, env: Env, n: int) -> Tensor:
        return self.fn(env, n)


class NotNode(Node):
    def __init__(self, child: Node, path: str) -> None:
        super().__init__(child.hrz, path)
        self.child = child
        self.kid = (child,)  # plain tuple: faster to reach than a registered submodule

    def ev(self, env: Env, n: int) -> Tensor:
        return -_sub(env, self.kid[0], n)


class NAry(Node):
    """and/or over flattened operands: ONE aggregation over the stacked (B, n, m) traces."""

    def __init__(self, agg, kids: list[Node], groups: list[tuple[str, int, int]], path: str) -> None:
        super().__init__(max(k.hrz for k in kids), path)
        self.agg, self.kids, self.groups = agg, tuple(kids), groups
        self.operands = nn.ModuleList(kids)

    def ev(self, env: Env, n: int) -> Tensor:
        out = self.agg(torch.stack([_sub(env, k, n) for k in self.kids], -1))
        if env.rec is not None:  # traces of flattened inner nodes, each aggregated on its own
            for path, lo, hi in self.groups:
                parts = [env.rec[k.path] for k in self.kids[lo:hi]]
                m = min(p.shape[1] for p in parts)
                env.rec[path] = self.agg(torch.stack([p[:, :m] for p in parts], -1))
        return out


class ImpliesNode(Node):
    def __init__(self, or_, lhs: Node, rhs: Node, path: str) -> None:
        super().__init__(max(lhs.hrz, rhs.hrz), path)
        self.or_, self.lhs, self.rhs, self.kid = or_, lhs, rhs, (lhs, rhs)

    def ev(self, env: Env, n: int) -> Tensor:
        lhs, rhs = self.kid
        return self.or_(torch.stack((-_sub(env, lhs, n), _sub(env, rhs, n)), -1))


class Window(Node):
    """F[a,b] / G[a,b]: ONE aggregation per window of b-a+1 samples (unfold, no loop over t)."""

    def __init__(self, agg, a: int, b: int, child: Node, path: str, sem_name: str = "classical",
                 where: str = "") -> None:
        super().__init__(b + child.hrz, path)
        self.agg, self.a, self.b, self.child, self.kid = agg, a, b, child, (child,)
        # min/max over the strided view allocate nothing per window; smooth aggregations do (budget.py)
        self.sem_name, self.where, self.streams = sem_name, where, sem_name in ("classical", "boolean")

    def ev(self, env: Env, n: int) -> Tensor:
        a, b = self.a, self.b
        c = _sub(env, self.kid[0], n + b)
        if a == b:  # a pure shift; every semantics' aggregation of one value is the identity
            return c[:, a : a + n]
        W = b - a + 1
        if self.streams:
            return self.agg(c[:, a : n + b].unfold(-1, W, 1))
        per_step = env.B * W
        check_entries(n * per_step, c.dtype, f"the window [{a}, {b}]{self.where}", self.sem_name)
        return chunked(lambda s, e: self.agg(c[:, a + s : e + b].unfold(-1, W, 1)), n, per_step, needs_grad(c))


class UntilNode(Node):
    """``OR_k AND(psi(t+k), AND_{j<=k} phi(t+j))`` vectorised over t; prefixes per semantics."""

    def __init__(self, sem, a: int, b: int, lhs: Node, rhs: Node, strict: bool, path: str, where: str = "") -> None:
        super().__init__(b + max(lhs.hrz, rhs.hrz), path)
        self.sem, self.a, self.b, self.strict, self.where = sem, a, b, strict, where
        self.lhs, self.rhs, self.kid = lhs, rhs, (lhs, rhs)

    def ev(self, env: Env, n: int) -> Tensor:
        a, b = self.a, self.b
        lhs, rhs = self.kid
        r1 = _sub(env, lhs, n + b)
        r2 = _sub(env, rhs, n + b)
        K = b - a + 1  # every semantics stacks (B, n, K, 2); sound's prefixes add (B, n, K, b + 1)
        per_step = env.B * (3 * K + (K * (b + 1) if self.sem.name == "sound" else b + 1))
        check_entries(n * per_step, r1.dtype, f"the Until interval [{a}, {b}]{self.where}", self.sem.name)
        return chunked(lambda s, e: self._block(r1[:, s : e + b], r2[:, s : e + b], e - s), n, per_step,
                       needs_grad(r1, r2))

    def _block(self, r1: Tensor, r2: Tensor, n: int) -> Tensor:
        """The trace on n steps from r1, r2 of n + b steps each."""
        a, b, sem = self.a, self.b, self.sem
        psi = r2[:, a:].unfold(-1, b - a + 1, 1)  # [t, i] = psi(t + a + i), (B, n, K)
        if not self.strict:
            pre = sem.prefix_and(r1.unfold(-1, b + 1, 1), a)  # [t, i] = AND phi(t .. t+a+i)
        else:
            # phi on [t, t+k-1]; the empty prefix (k = 0) is +inf, which every AND ignores exactly.
            inf = r1.new_full((r1.shape[0], n, 1), float("inf"))
            if b == 0:
                pre = inf
            else:
                head = sem.prefix_and(r1[:, : n + b - 1].unfold(-1, b, 1), max(a - 1, 0))
                pre = torch.cat((inf, head), -1) if a == 0 else head
        pair = sem.and_(torch.stack((psi, pre), -1))
        return pair[..., 0] if a == b else sem.or_(pair)


class Constant(Node):
    def __init__(self, value: float, path: str) -> None:
        super().__init__(0, path)
        self.value = value

    def ev(self, env: Env, n: int) -> Tensor:
        return torch.full((env.B, n), self.value, dtype=env.dtype, device=env.device)


def holds(fn: Fn, strict: bool) -> Fn:
    """A robustness trace as a Boolean one: +1 where ``mu >= 0`` (``> 0`` if strict), -1 elsewhere (and NaN)."""

    def boolean(env: Env, n: int) -> Tensor:
        mu = fn(env, n)
        ok = mu > 0 if strict else mu >= 0
        return torch.where(ok, 1.0, -1.0).to(env.dtype)

    return boolean
