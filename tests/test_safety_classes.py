"""Safety conjuncts -> CBF rows b(s) = s'Qs + q's + c >= 0, with their class."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from stlctl.spec import parse_spec
from stlctl.spec.errors import SafetyClassError

SIG = {"p": 3, "v": 2, "x": 1, "y": 1}


def barriers(text: str):  # noqa: ANN201
    return parse_spec(text, "s.stl", SIG, 0.5).barriers


def test_affine_rows_exact() -> None:
    (b,) = barriers("safety = G[0, 4] (2 * p.x - p.z / 2 + 1 >= 3 * x)")
    assert b.kind == "affine" and (b.a, b.b) == (0, 4)
    s = {"p": torch.tensor([[0.3, 9.0, -1.0]]), "x": torch.tensor([[0.2]])}
    assert float(b.value(s)[0]) == pytest.approx(2 * 0.3 + 0.5 + 1 - 0.6)


def test_ball_avoid_is_convex_and_ball_stay_concave() -> None:
    out, inside = barriers("region o = ball([1, 2, 3], 0.5)\nsafety = G[0, 2] (p not in o) and G[0, 2] (p in o)")
    assert out.kind == "convex quadratic" and inside.kind == "concave quadratic"
    p = torch.tensor([[1.0, 2.0, 4.0]])  # distance 1 from the centre
    assert float(out.value({"p": p})[0]) == pytest.approx(1.0 - 0.25)
    assert float(inside.value({"p": p})[0]) == pytest.approx(0.25 - 1.0)


def test_norm_comparison_is_squared() -> None:
    (b,) = barriers("safety = G[0, 2] (norm(v - [1, 1]) >= 0.3)")
    assert b.kind == "convex quadratic"
    np.testing.assert_allclose(b.Q, np.eye(2))
    (c,) = barriers("safety = G[0, 2] (0.3 >= norm(v))")
    assert c.kind == "concave quadratic"
    v = torch.tensor([[0.1, 0.2]])
    assert float(c.value({"v": v})[0]) == pytest.approx(0.09 - 0.05)


def test_box_stay_gives_one_affine_row_per_face() -> None:
    rows = barriers("region r = box([0, 0], [1, 2])\nsafety = G[0, 3] (v in r)")
    assert [r.kind for r in rows] == ["affine"] * 4
    v = torch.tensor([[0.25, 1.5]])
    vals = sorted(float(r.value({"v": v})[0]) for r in rows)
    assert vals == pytest.approx(sorted([0.25, 0.75, 1.5, 0.5]))


def test_products_and_dot() -> None:
    (b,) = barriers("safety = G[0, 1] (dot(v, v) - (x - 1) ^ 2 * 0 <= 4)")
    assert b.kind == "concave quadratic"
    (c,) = barriers("safety = G[0, 1] ((x - y) * (x - y) >= 0.01)")
    assert c.kind == "convex quadratic"


def test_conjunction_inside_always_splits() -> None:
    rows = barriers("safety = G[0, 5] (x >= 0 and y <= 1)")
    assert [r.kind for r in rows] == ["affine", "affine"]


@pytest.mark.parametrize("text,needle", [
    ("safety = F[0, 3] (x > 1)", "must be G[a,b] (predicate)"),
    ("safety = G[0, 3] (x > 1) or G[0, 3] (y > 1)", "must be G[a,b] (predicate)"),
    ("safety = G[0, 3] F[0, 1] (x > 1)", "needs a predicate"),
    ("safety = G[0, 3] (x > 1 or y > 1)", "needs a predicate"),
    ("safety = G[0, 3] (abs(x) > 1)", "not affine or quadratic"),  # abs(x) < 1 is two rows
    ("safety = G[0, 3] (x * y >= 1)", "indefinite"),
    ("safety = G[0, 3] (x ^ 3 >= 1)", "not affine or quadratic"),
    ("safety = G[0, 3] (x * x * x >= 1)", "not affine or quadratic"),
    ("region r = box([0, 0], [1, 1])\nsafety = G[0, 3] (v not in r)", "disjunction"),
])
def test_rejected_safety(text: str, needle: str) -> None:
    with pytest.raises(SafetyClassError) as info:
        barriers(text)
    assert needle in info.value.message
    # the position is on the safety line, inside the formula (after "safety = ")
    assert info.value.pos.line == len(text.splitlines()) and info.value.pos.col > len("safety = ")
