"""The STL abstract syntax tree: frozen dataclasses that remember where they came from.

Two families of nodes:

* **Expressions** (:class:`Expr`) are real-valued functions of the signals at one time step:
  scalars (``shape == 0``) or vectors (``shape == n``).
* **Formulas** (:class:`Formula`) are STL formulas. Their classical robustness at time ``t`` is

  ====================  ==================================================================
  ``Predicate(mu)``     ``mu(x_t)``  (``a >= b`` gives ``mu = a - b``; ``a <= b`` gives ``b - a``)
  ``InRegion``          box: ``min_i min(p_i - lo_i, hi_i - p_i)``; ball: ``r - ||p - c||``
                        (negated: the negation of that)
  ``Not(f)``            ``-rho(f, t)``
  ``And(f_1..f_m)``     ``min_i rho(f_i, t)``        (n-ary, flattened)
  ``Or(f_1..f_m)``      ``max_i rho(f_i, t)``
  ``Implies(f, g)``     ``max(-rho(f, t), rho(g, t))``
  ``Eventually[a,b] f`` ``max_{t' in [t+a, t+b]} rho(f, t')``
  ``Always[a,b] f``     ``min_{t' in [t+a, t+b]} rho(f, t')``
  ``Until[a,b](f, g)``  ``max_{k in [a,b]} min(rho(g, t+k), min_{j in [0,k]} rho(f, t+j))``
                        (non-strict; strict takes ``j in [0, k-1]``)
  ====================  ==================================================================

Interval bounds are whole steps here; seconds were converted by the parser. Every node carries a
:class:`Pos` (line, column, end column) so later stages can point at the source.
"""

from __future__ import annotations

from stlctl.spec.nodes import (  # noqa: F401 - the node classes are part of this module's API
    NOPOS,
    Always,
    And,
    Ball,
    BinOp,
    BoolConst,
    Box,
    Call,
    Eventually,
    Expr,
    Formula,
    Implies,
    Index,
    InRegion,
    Neg,
    Not,
    Num,
    Or,
    Pos,
    Predicate,
    Region,
    Signal,
    Until,
    Vec,
    VecConst,
)


def children(f: Formula) -> tuple[Formula, ...]:
    if isinstance(f, (And, Or)):
        return f.children
    if isinstance(f, (Not, Eventually, Always)):
        return (f.child,)
    if isinstance(f, (Implies, Until)):
        return (f.lhs, f.rhs)
    return ()


def horizon(f: Formula) -> int:
    """``hrz``: the number of steps after ``t`` that ``rho(f, t)`` reads (Dokhanchi et al. 2014)."""
    if isinstance(f, (Eventually, Always)):
        return f.b + horizon(f.child)
    if isinstance(f, Until):
        return f.b + max(horizon(f.lhs), horizon(f.rhs))
    return max((horizon(c) for c in children(f)), default=0)


def conjuncts(f: Formula) -> tuple[Formula, ...]:
    return f.children if isinstance(f, And) else (f,)


def make_and(parts: list[Formula] | tuple[Formula, ...], pos: Pos = NOPOS) -> Formula:
    """n-ary conjunction, flattened, with ``true`` dropped and ``false`` absorbing."""
    return _flatten(parts, And, absorbing=False, pos=pos)


def make_or(parts: list[Formula] | tuple[Formula, ...], pos: Pos = NOPOS) -> Formula:
    """n-ary disjunction, flattened, with ``false`` dropped and ``true`` absorbing."""
    return _flatten(parts, Or, absorbing=True, pos=pos)


def _flatten(parts: list[Formula] | tuple[Formula, ...], cls: type[And] | type[Or], absorbing: bool,
             pos: Pos) -> Formula:
    # One rule for both: nested nodes of the same kind merge, the neutral constant goes, the
    # absorbing one decides the whole formula, and an empty result is the neutral constant.
    flat: list[Formula] = []
    for p in parts:
        for c in (p.children if isinstance(p, cls) else (p,)):
            if isinstance(c, BoolConst):
                if c.value == absorbing:
                    return BoolConst(absorbing, pos=c.pos)
                continue
            flat.append(c)
    if not flat:
        return BoolConst(not absorbing, pos=pos)
    return flat[0] if len(flat) == 1 else cls(tuple(flat), pos=pos)


def signals_used(node: Formula | Expr) -> set[str]:
    """Names of all robot signals a formula or expression reads."""
    out: set[str] = set()

    def walk(n: object) -> None:
        if isinstance(n, Signal):
            out.add(n.name)
        elif isinstance(n, (Index, Neg)):
            walk(n.expr)
        elif isinstance(n, BinOp):
            walk(n.lhs)
            walk(n.rhs)
        elif isinstance(n, (Vec, Call)):
            for x in (n.items if isinstance(n, Vec) else n.args):
                walk(x)
        elif isinstance(n, Predicate):
            walk(n.mu)
        elif isinstance(n, InRegion):
            walk(n.expr)
        elif isinstance(n, Formula):
            for c in children(n):
                walk(c)

    walk(node)
    return out


def regions_used(f: Formula) -> dict[str, Box | Ball]:
    """Every region the formula tests, by name; an unnamed (inline) one under a key of its own
    (``"<inline box([0, 0], [1, 1])>"``): under its empty name only the first of them was kept."""
    out: dict[str, Box | Ball] = {}

    def walk(n: Formula) -> None:
        if isinstance(n, InRegion):
            r = n.region
            key = r.name or f"<inline {r.kind}{(r.lo, r.hi) if isinstance(r, Box) else (r.center, r.radius)}>"
            out.setdefault(key, r)
        for c in children(n):
            walk(c)

    walk(f)
    return out


# Deepest nesting of formulas and expressions a spec may have. Every later stage (printing,
# CBF classification, compiling, evaluating) walks the tree recursively with a few Python frames
# per level; 200 levels stay far below Python's default limit of 1000 frames, and real specs
# nest fewer than 20. A chain of binary operators (``x + x + ... + x``) counts one level per operator.
MAX_NESTING = 200


def subnodes(n: object) -> tuple[object, ...]:
    """The direct sub-formulas and sub-expressions of any AST node."""
    if isinstance(n, Predicate):
        return (n.mu, n.lhs, n.rhs)
    if isinstance(n, InRegion):
        return (n.expr,)
    if isinstance(n, Formula):
        return children(n)
    if isinstance(n, (Index, Neg)):
        return (n.expr,)
    if isinstance(n, BinOp):
        return (n.lhs, n.rhs)
    if isinstance(n, Vec):
        return n.items
    if isinstance(n, Call):
        return n.args
    return ()


def tree_stats(root: object) -> dict[int, tuple[int, int]]:
    """``id(node) -> (height, expanded size)`` for every node under ``root``, iteratively.

    Memoised by identity: ``let`` substitution shares subtrees, so a spec can denote a tree far
    larger than its text (each ``let b = a + a`` doubles it); this counts it without expanding it.
    """
    memo: dict[int, tuple[int, int]] = {}
    stack: list[tuple[object, bool]] = [(root, False)]
    while stack:
        node, ready = stack.pop()
        if id(node) in memo:
            continue
        kids = subnodes(node)
        if ready or not kids:
            stats = [memo[id(k)] for k in kids]
            memo[id(node)] = (1 + max((h for h, _ in stats), default=0), 1 + sum(n for _, n in stats))
            continue
        stack.append((node, True))
        stack.extend((k, False) for k in kids if id(k) not in memo)
    return memo


def too_deep(root: Formula | Expr, limit: int = MAX_NESTING,
             memo: dict[int, tuple[int, int]] | None = None) -> Formula | Expr | None:
    """The node at nesting level ``limit + 1`` on the deepest path below ``root``, or None.

    Iterative, so it works on trees of any depth, unlike the recursive walks elsewhere.
    ``memo``: the result of :func:`tree_stats` for ``root``, if already computed.
    """
    memo = memo if memo is not None else tree_stats(root)
    if memo[id(root)][0] <= limit + 1:
        return None
    node: object = root
    for _ in range(limit + 1):
        node = max(subnodes(node), key=lambda k: memo[id(k)][0])
    return node  # type: ignore[return-value]


def expanded_size(root: Formula | Expr, memo: dict[int, tuple[int, int]] | None = None) -> int:
    """Number of nodes of the tree with every shared (``let``) subtree counted at each use."""
    return (memo if memo is not None else tree_stats(root))[id(root)][1]
