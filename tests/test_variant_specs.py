"""The spec files of our own per robot (issue 13, ``specs/variants/``): each parses against the robot
its name says, its safety conjuncts are all filter rows, nothing is already false at t = 0 from the
robot's starts, and it differs from the shipped spec of that robot (other regions, order or times)."""

from __future__ import annotations

from pathlib import Path

import pytest

from stlctl.api.authoring import start_violations
from stlctl.robots.descriptor import load_robot
from stlctl.spec import load_spec
from stlctl.spec.pretty import tree_lines

SPECS = Path(__file__).resolve().parents[1] / "stlctl" / "resources" / "specs"
ROBOT_OF = {"baxter_": ("baxter", "baxter_pick_place"), "firefighting_": ("firefighting", "firefighting"),
            "reach_avoid_": ("unicycle", "reach_avoid")}
VARIANTS = sorted((SPECS / "variants").glob("*.stl"))


def robot_of(path: Path) -> tuple[str, str]:
    return next(v for prefix, v in ROBOT_OF.items() if path.stem.startswith(prefix))


def test_two_variants_per_robot() -> None:
    per_robot = [robot_of(p)[0] for p in VARIANTS]
    assert {r: per_robot.count(r) for r in set(per_robot)} == {"baxter": 2, "firefighting": 2, "unicycle": 2}


@pytest.mark.parametrize("path", VARIANTS, ids=lambda p: p.stem)
def test_variant_is_a_trainable_spec_that_differs_from_the_shipped_one(path: Path) -> None:
    robot_name, shipped = robot_of(path)
    robot = load_robot(robot_name)
    spec = load_spec(path, robot)
    base = load_spec(SPECS / f"{shipped}.stl", robot)
    assert spec.barriers, "the filter needs safety rows"
    assert len(spec.barriers) == len(base.barriers)  # the same kinds of danger as the shipped task
    assert tree_lines(spec.task, spec.dt) != tree_lines(base.task, base.dt)
    assert start_violations(spec, robot, n=300) == []
