"""The shipped iiwa and Panda specs are satisfiable: the scripted reference (tests/reference/arm.py)
satisfies each from >= 95 % of the initial states (20 here; 100 in docs/results.md: ``python
tests/test_urdf_reference.py 100``), judged by stlctl's own classical robustness."""

from __future__ import annotations

import sys
import time

import numpy as np
import pytest
import torch
from reference.arm import run_reference, waypoints

from stlctl.robots.descriptor import ROBOTS_DIR, load_robot
from stlctl.spec import load_spec
from stlctl.spec.robustness import compile_formula

torch.set_num_threads(1)
SPECS = ROBOTS_DIR.parent / "specs"
# Nominal postures (the centre of each descriptor's init box) for the null-space pull.
Q_REST = {"iiwa": [0.0, 0.48, 0.0, -1.79, 0.0, 0.88, 0.0], "panda": [0.0, -0.31, 0.0, -2.34, 0.0, 2.03, 0.785]}
CASES = [(r, f"{r}_{t}") for r in ("iiwa", "panda") for t in ("reach_avoid", "pick_place")]


def _centre(region) -> np.ndarray:  # noqa: ANN001 - a spec Box or Ball
    if region.kind == "box":
        return (np.asarray(region.lo, dtype=float) + np.asarray(region.hi, dtype=float)) / 2
    return np.asarray(region.center, dtype=float)


def plan(spec) -> tuple[list, float]:  # noqa: ANN001 - a loaded Spec
    """Timed tool waypoints for the spec's regions: over the ball between pick and place, or from
    above into the goal; and the horizon in seconds."""
    reg = spec.all_regions()
    if "pick" in reg:
        pick, place = _centre(reg["pick"]), _centre(reg["place"])
        over = (pick + place) / 2
        over[2] = reg["obs"].center[2] + reg["obs"].radius + 0.12
        return [(0.0, None), (1.5, pick), (2.5, pick), (3.5, over), (4.5, place), (6.0, place)], 6.0
    goal = _centre(reg["goal"])
    return [(0.0, None), (1.2, goal + [0.0, 0.0, 0.15]), (2.4, goal), (4.0, goal)], 4.0


def reference_robustness(robot_name: str, spec_name: str, n: int, seed: int = 7) -> tuple[np.ndarray, np.ndarray]:
    """Classical robustness of the whole spec and of its safety part on ``n`` reference runs."""
    robot = load_robot(robot_name)
    spec = load_spec(SPECS / f"{spec_name}.stl", robot)
    whole, safety = compile_formula(spec.formula, "classical"), compile_formula(spec.safety, "classical")
    points, horizon = plan(spec)
    system, rng = robot.make_system(), np.random.default_rng(seed)
    rho, rho_safe = [], []
    try:
        for _ in range(n):
            xs = run_reference(system, system.sample_initial_state(rng), waypoints(points), horizon,
                               np.asarray(Q_REST[robot_name]))
            sig = {k: v[None] for k, v in robot.signals_of(torch.as_tensor(xs)).items()}
            rho.append(whole(sig).item())
            rho_safe.append(safety(sig).item())
    finally:
        system.close()
    return np.array(rho), np.array(rho_safe)


@pytest.mark.slow
@pytest.mark.parametrize(("robot", "spec"), CASES)
def test_reference_satisfies_the_spec(robot, spec):
    rho, rho_safe = reference_robustness(robot, spec, 20)
    assert (rho > 0).sum() >= 19, f"{spec}: {(rho > 0).sum()}/20, min {rho.min():.4f}"
    assert (rho_safe > 0).all()


if __name__ == "__main__":  # the 100-start numbers of docs/results.md
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 100
    for robot, spec in CASES:
        start = time.perf_counter()
        rho, rho_safe = reference_robustness(robot, spec, n)
        print(f"{spec}: {(rho > 0).sum()}/{n} satisfy, {(rho_safe > 0).sum()}/{n} safe, "
              f"min rho {rho.min():.4f}, median {np.median(rho):.4f}, {time.perf_counter() - start:.0f} s")
