"""STL robustness as a torch module: compile an AST once, evaluate batches of signals.

``compile_formula(f, semantics)`` walks the AST once into a tree of small modules; ``forward``
then only calls them. Conventions (``rho(phi, t)`` reads only samples ``t .. t + hrz(phi)``):

* **Signals** are ``{name: Tensor (B, T+1, d)}``; a ``dim == 1`` signal ``(B, T+1, 1)`` acts as a
  scalar. All signals a formula reads must share B and T+1; dtype and device follow them
  (float32 or float64, CPU or CUDA).
* **Valid mode.** Node ``phi`` has the trace ``rho(phi, t)`` for ``t = 0 .. T - hrz(phi)``, never
  padded: ``rho(phi, t)`` reads samples ``t .. t + hrz(phi)`` only. n-ary and binary nodes crop their
  children to the shortest. Signals with fewer than ``hrz + 1`` samples raise :class:`HorizonError`.
* ``forward`` returns ``rho(phi, 0)`` of shape ``(B,)``. It asks each node only for the time steps
  its parent reads (a child of ``G[a,b]`` computes ``n + b`` steps when the parent needs ``n``),
  which gives exactly the values of the full valid traces at a fraction of the cost.
* ``traces`` returns every node's full valid trace ``(B, T+1 - hrz(node))``, keyed by path:
  ``"root"``; the i-th operand of an and/or ``"<path>.<i>"``; the operand of not/F/G
  ``"<path>.child"``; the sides of ->/U ``"<path>.lhs"`` / ``"<path>.rhs"``. Nested and-in-and
  (or-in-or) nodes are flattened into their parent's ONE aggregation; their own traces are still
  reported, computed on their own.

Semantics (``semantics.py``): ``classical`` (min/max), ``sound`` (Varnai–Dimarogonas, ``nu``),
``lse`` (logsumexp, ``temperature``). Until is non-strict (``phi`` must hold on ``[t, t']``),
strict with ``strict_until=True`` (on ``[t, t')``, rtamt's variant). In every semantics::

    phi U[a,b] psi  =  OR_{k in [a,b]}  AND( psi(t+k),  AND_{j in [0,k]} phi(t+j) )   (j < k: strict)
    phi -> psi      =  OR(-phi, psi)        not phi = -phi        F = OR over the window, G = AND

``true``/``false`` (a constant that ``make_and``/``make_or`` could not fold away, e.g. ``true U p``)
is a constant trace of ``+1e6`` / ``-1e6``: finite, so no inf or NaN reaches any gradient.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace

from torch import Tensor, nn

from stlctl.errors import UserError
from stlctl.spec import ast
from stlctl.spec.operators import Atom, Constant, ImpliesNode, NAry, Node, NotNode, UntilNode, Window, holds
from stlctl.spec.predicates import Const, Env, compile_predicate, compile_region
from stlctl.spec.predicates import where as _where
from stlctl.spec.semantics import make_semantics

TRUE_VALUE = 1e6  # robustness of `true`; `false` is -TRUE_VALUE


class HorizonError(UserError, ValueError):
    """The signals are shorter than the formula's horizon needs (``hrz + 1`` samples).

    ``HorizonError(message)`` like any ValueError; :meth:`too_short` builds the standard message and
    sets ``horizon``, ``needed`` (samples) and ``given`` (samples).
    """

    def __init__(self, message: str, *, horizon: int | None = None, given: int | None = None) -> None:
        super().__init__(message)
        self.horizon, self.given = horizon, given
        self.needed = None if horizon is None else horizon + 1

    @classmethod
    def too_short(cls, horizon: int, given: int, signal: str | None = None) -> HorizonError:
        which = f" (signal {signal!r})" if signal else ""
        return cls(
            f"the formula's horizon is {horizon} steps, so it needs signals of at least {horizon + 1} "
            f"samples; got {given} samples{which}", horizon=horizon, given=given)


class MissingSignalError(UserError, KeyError):
    """The formula reads a signal that the given dict does not have."""

    def __init__(self, name: str, given: list[str]) -> None:
        self.name, self.given = name, given
        have = ", ".join(repr(g) for g in given) or "none"
        self.message = f"the formula reads signal {name!r}, which is not among the given signals ({have})"
        super().__init__(self.message)

    def __str__(self) -> str:  # KeyError would print the repr of the message
        return self.message


# ---------------------------------------------------------------- compiler


def _flatten(f: ast.And | ast.Or, path: str, leaves: list, groups: list, top: bool = True) -> None:
    """Operands of nested same-kind and/or, with the paths they have in the AST."""
    if not f.children:
        raise ValueError(f"an empty {type(f).__name__.lower()}{_where(f)}")
    start = len(leaves)
    for i, c in enumerate(f.children):
        p = f"{path}.{i}"
        if type(c) is type(f):
            _flatten(c, p, leaves, groups, top=False)
        else:
            leaves.append((c, p))
    if not top:
        groups.append((path, start, len(leaves)))


def _compile(f: ast.Formula, path: str, sem, strict: bool) -> Node:
    if isinstance(f, ast.Predicate):
        consts: list[Const] = []
        fn = compile_predicate(f, consts)
        if getattr(sem, "boolean", False):
            fn = holds(fn, strict=f.op in (">", "<"))
        return Atom(fn, consts, path)
    if isinstance(f, ast.InRegion):
        consts = []
        if getattr(sem, "boolean", False):  # `in` holds on the closed region, `not in` off it
            inside = holds(compile_region(replace(f, negated=False), consts, sem.and_), strict=False)
            return Atom((lambda env, n: -inside(env, n)) if f.negated else inside, consts, path)
        return Atom(compile_region(f, consts, sem.and_), consts, path)
    if isinstance(f, ast.BoolConst):
        return Constant(TRUE_VALUE if f.value else -TRUE_VALUE, path)
    if isinstance(f, ast.Not):
        return NotNode(_compile(f.child, f"{path}.child", sem, strict), path)
    if isinstance(f, (ast.And, ast.Or)):
        leaves: list = []
        groups: list = []  # (path, lo, hi): a nested and/or whose operands are leaves[lo:hi]
        _flatten(f, path, leaves, groups)
        kids = [_compile(c, p, sem, strict) for c, p in leaves]
        return NAry(sem.and_ if isinstance(f, ast.And) else sem.or_, kids, groups, path)
    if isinstance(f, ast.Implies):
        lhs = _compile(f.lhs, f"{path}.lhs", sem, strict)
        return ImpliesNode(sem.or_, lhs, _compile(f.rhs, f"{path}.rhs", sem, strict), path)
    if isinstance(f, (ast.Eventually, ast.Always, ast.Until)):
        if not 0 <= f.a <= f.b:
            raise ValueError(f"interval [{f.a}, {f.b}] needs 0 <= a <= b (whole steps){_where(f)}")
        if isinstance(f, ast.Until):
            lhs = _compile(f.lhs, f"{path}.lhs", sem, strict)
            rhs = _compile(f.rhs, f"{path}.rhs", sem, strict)
            return UntilNode(sem, f.a, f.b, lhs, rhs, strict, path, _where(f))
        agg = sem.or_ if isinstance(f, ast.Eventually) else sem.and_
        return Window(agg, f.a, f.b, _compile(f.child, f"{path}.child", sem, strict), path, sem.name, _where(f))
    raise TypeError(f"not a formula node: {type(f).__name__}")


def _signal_dims(f: ast.Formula) -> dict[str, int]:
    """Every signal the formula reads, with its dimension (one dimension per name)."""
    dims: dict[str, int] = {}

    def walk(n: object) -> None:
        if isinstance(n, ast.Signal):
            if dims.setdefault(n.name, n.dim) != n.dim:
                raise ValueError(f"signal {n.name!r} is used with dimensions {dims[n.name]} and {n.dim}")
        elif isinstance(n, (ast.Index, ast.Neg)):
            walk(n.expr)
        elif isinstance(n, ast.BinOp):
            walk(n.lhs)
            walk(n.rhs)
        elif isinstance(n, (ast.Vec, ast.Call)):
            for x in n.items if isinstance(n, ast.Vec) else n.args:
                walk(x)
        elif isinstance(n, ast.Predicate):
            walk(n.mu)
        elif isinstance(n, ast.InRegion):
            walk(n.expr)
        elif isinstance(n, ast.Formula):
            for c in ast.children(n):
                walk(c)

    walk(f)
    return dims


class Robustness(nn.Module):
    """A compiled formula. ``rob(signals) -> (B,)``; ``rob.traces(signals)``; ``rob.horizon`` (steps)."""

    def __init__(self, formula: ast.Formula, semantics: str = "classical", *, nu: float = 5.0,
                 temperature: float = 10.0, strict_until: bool = False) -> None:
        super().__init__()
        self.formula, self.semantics, self.strict_until = formula, semantics, bool(strict_until)
        self.sem = make_semantics(semantics, nu=nu, temperature=temperature)
        self.signal_dims = _signal_dims(formula)
        self.root = _compile(formula, "root", self.sem, self.strict_until)
        self.horizon: int = self.root.hrz
        self._fast = (self.root,)

    def _env(self, signals: Mapping[str, Tensor], record: bool) -> Env:
        if not isinstance(signals, Mapping):
            kind = type(signals).__name__
            raise TypeError(f"signals must be a dict name -> tensor (B, T+1, d), not {kind}")
        names = list(self.signal_dims) or list(signals)[:1]
        if not names:
            raise ValueError("no signals given: cannot tell the batch size and length")
        sig: dict[str, Tensor] = {}
        first = None
        for name in names:
            if name not in signals:
                raise MissingSignalError(name, list(signals))
            x = signals[name]
            dim = self.signal_dims.get(name, x.shape[-1] if isinstance(x, Tensor) and x.ndim else 1)
            if not isinstance(x, Tensor) or x.ndim != 3 or x.shape[-1] != dim:
                got = tuple(x.shape) if isinstance(x, Tensor) else type(x).__name__
                raise ValueError(f"signal {name!r} must be a tensor of shape (B, T+1, {dim}), got {got}")
            if not x.is_floating_point():
                raise TypeError(f"signal {name!r} must be floating point, got {x.dtype}")
            if first is None:
                first = (name, x)
            elif x.shape[:2] != first[1].shape[:2]:
                raise ValueError(
                    f"signals {first[0]!r} and {name!r} differ in batch size or length: "
                    f"{tuple(first[1].shape[:2])} vs {tuple(x.shape[:2])}"
                )
            sig[name] = x[..., 0] if dim == 1 else x
        name0, x0 = first  # type: ignore[misc]
        B, T1 = x0.shape[0], x0.shape[1]
        if self.horizon + 1 > T1:
            raise HorizonError.too_short(self.horizon, T1, name0 if self.signal_dims else None)
        return Env(sig, B, T1, x0.dtype, x0.device, {} if record else None)

    def forward(self, signals: Mapping[str, Tensor]) -> Tensor:
        """Robustness at t = 0 of every batch row, shape (B,)."""
        return self._fast[0].ev(self._env(signals, False), 1)[:, 0]

    def traces(self, signals: Mapping[str, Tensor]) -> dict[str, Tensor]:
        """Every node's valid-mode trace (B, T+1 - hrz(node)), keyed by path ("root", "root.0", ...)."""
        env = self._env(signals, True)
        root = self._fast[0].ev(env, env.T1 - self.horizon)
        rec = env.rec or {}
        return {"root": root, **dict(sorted(rec.items()))}

    def extra_repr(self) -> str:
        return f"semantics={self.semantics!r}, horizon={self.horizon}, strict_until={self.strict_until}"


def compile_formula(formula: ast.Formula, semantics: str = "classical", *, nu: float = 5.0,
                    temperature: float = 10.0, strict_until: bool = False) -> Robustness:
    """Compile ``formula`` once into a :class:`Robustness` module.

    ``semantics``: ``"classical"`` (exact min/max: reporting and verdicts), ``"sound"``
    (Varnai–Dimarogonas with ``nu``: sign-exact and smooth, for training) or ``"lse"`` (logsumexp
    with ``temperature``). ``strict_until``: rtamt's strict Until instead of the default non-strict.
    """
    return Robustness(formula, semantics, nu=nu, temperature=temperature, strict_until=strict_until)
