"""Scripted reference controllers for the Create 2 descriptors (test fixtures, not learners).

They prove that ``specs/firefighting.stl`` on ``robots/firefighting.yaml`` and
``specs/reach_avoid.stl`` on ``robots/unicycle.yaml`` are satisfiable in the simulated physics:
a hand-written plan of waypoints per robot, followed by a go-to-point law on the unicycle

    e = wrap(atan2(dy, dx) - theta),  omega = clip(k_w e),  v = v_max min(1, dist / r_slow) max(cos e, 0)

(the cosine factor turns in place when facing away; ``r_slow`` only for a waypoint the robot
stops at). Waypoints are advanced when the robot is inside the region it must visit with a
margin, so the robustness of each visit is at least that margin. A robot yields (slows down) to
a robot close ahead of it, with the higher-numbered robot yielding when both are ahead of each other.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np

from stlctl.robots.ground_scene import Region, scene_regions

V_MAX, W_MAX = 0.75, math.pi / 2
K_W = 2.5          # 1/s heading gain: k_w * dt = 0.83 < 1 at 3 Hz, no overshoot through the motor lag
R_SLOW = 0.6       # m, linear slow-down radius before a stop
STOP_TOL = 0.04    # m, close enough to a stop point: hold still instead of circling it
YIELD_DIST = 0.85  # m, centre distance below which a robot yields to one ahead of it


@dataclass
class Waypoint:
    """Drive to ``target``; done once ``done(p)`` holds; ``stop``: slow down and park there."""

    target: np.ndarray
    done: Callable[[np.ndarray], bool]
    stop: bool = False


def _inside(region: Region, margin: float) -> Callable[[np.ndarray], bool]:
    return lambda p: bool(region.margin(p) >= margin)


def _never(p: np.ndarray) -> bool:
    return False


def go_to(x: np.ndarray, wp: Waypoint) -> tuple[float, float]:
    """Unicycle law towards ``wp.target`` from state ``[px, py, s, c]``."""
    d = wp.target - x[:2]
    dist = float(np.hypot(*d))
    if wp.stop and dist < STOP_TOL:
        return 0.0, 0.0
    err = math.remainder(math.atan2(d[1], d[0]) - math.atan2(x[2], x[3]), 2 * math.pi)
    omega = float(np.clip(K_W * err, -W_MAX, W_MAX))
    speed = V_MAX * (min(1.0, dist / R_SLOW) if wp.stop else 1.0)
    return speed * max(math.cos(err), 0.0), omega


class ScriptedFleet:
    """Per-robot waypoint lists, advanced on arrival, with yielding between robots."""

    def __init__(self, plans: list[list[Waypoint]]) -> None:
        self.plans = plans
        self.index = [0] * len(plans)

    def __call__(self, x: np.ndarray) -> np.ndarray:
        xs = np.asarray(x, dtype=np.float64).reshape(len(self.plans), 4)
        u = np.zeros((len(self.plans), 2))
        for k, plan in enumerate(self.plans):
            while self.index[k] < len(plan) - 1 and plan[self.index[k]].done(xs[k, :2]):
                self.index[k] += 1
            u[k] = go_to(xs[k], plan[self.index[k]])
        for k in range(len(self.plans)):
            for j in range(len(self.plans)):
                if j != k and self._yields(xs, k, j):
                    dist = float(np.hypot(*(xs[j, :2] - xs[k, :2])))
                    u[k, 0] *= float(np.clip((dist - 0.5) / (YIELD_DIST - 0.5), 0.0, 1.0))
        return u.reshape(-1)

    @staticmethod
    def _ahead(xs: np.ndarray, k: int, j: int) -> bool:
        d = xs[j, :2] - xs[k, :2]
        dist = float(np.hypot(*d))
        return dist < YIELD_DIST and float(d @ xs[k, [3, 2]]) > 0.3 * dist  # within ~73 deg of the heading

    def _yields(self, xs: np.ndarray, k: int, j: int) -> bool:
        return self._ahead(xs, k, j) and (not self._ahead(xs, j, k) or k > j)


def firefighting_plan(robot: Any, x0: np.ndarray) -> ScriptedFleet:
    """Ambulances: fire (west half, one north, one south) then hospital; engine: hydrant, then fire (east)."""
    _, reg = scene_regions(robot)
    return ScriptedFleet(team_plans(reg["fire"], reg["hospital"], reg["hydrant"], x0))


def teams_plan(robot: Any, x0: np.ndarray) -> ScriptedFleet:
    """robots/firefighting{6,12}.yaml: team j (regions ``*_a``, ``*_b``, ...) is robots 3j+1..3j+3."""
    _, reg = scene_regions(robot)
    xs, plans = np.asarray(x0).reshape(-1, 12), []
    for j, team in enumerate("abcdefgh"[:len(xs)]):
        plans += team_plans(reg[f"fire_{team}"], reg[f"hospital_{team}"], reg[f"hydrant_{team}"], xs[j])
    return ScriptedFleet(plans)


def team_plans(fire: Region, hos: Region, hyd: Region, x0: np.ndarray) -> list[list[Waypoint]]:
    """The waypoint lists of one team (two ambulances, then the engine) from its start ``x0`` (12,)."""
    (fx0, fy0), (fx1, fy1) = fire.lo, fire.hi
    fcy, hcx, hcy = (fy0 + fy1) / 2, (hos.lo[0] + hos.hi[0]) / 2, (hos.lo[1] + hos.hi[1]) / 2
    x0 = np.asarray(x0).reshape(3, 4)
    north = 0 if x0[0, 1] >= x0[1, 1] else 1  # the northern ambulance takes the northern slots: no crossing
    plans: list[list[Waypoint]] = [[], []]
    for k in (0, 1):
        side = 1.0 if k == north else -1.0
        plans[k] = [Waypoint(np.array([fx0 + 0.45, fcy + 0.35 * side]), _inside(fire, 0.25)),
                    Waypoint(np.array([hcx, hcy + 0.7 * side]), _never, stop=True)]
    hyd_c = (np.asarray(hyd.lo) + np.asarray(hyd.hi)) / 2
    plans.append([Waypoint(hyd_c, _inside(hyd, 0.15)),
                  Waypoint(np.array([fx1 - 0.45, fcy]), _never, stop=True)])
    return plans


def reach_avoid_plan(robot: Any, x0: np.ndarray) -> ScriptedFleet:
    """Pass the obstacle on the side of the start (0.3 m clear of its disc), then park in the goal."""
    _, reg = scene_regions(robot)
    obs, goal = reg["obs"], reg["goal"]
    ox, oy = obs.center
    side = 1.0 if float(np.asarray(x0)[1]) >= oy else -1.0
    via = np.array([ox, oy + side * (obs.radius + 0.3)])
    return ScriptedFleet([[Waypoint(via, lambda p: bool(p[0] >= ox - 0.1)),
                           Waypoint(np.asarray(goal.center, dtype=np.float64), _never, stop=True)]])


PLANS = {"firefighting": (firefighting_plan, 45), "unicycle": (reach_avoid_plan, 30),
         "firefighting6": (teams_plan, 45), "firefighting12": (teams_plan, 45)}


def run_reference(robot: Any, x0: np.ndarray, system: Any = None, steps: int | None = None) -> np.ndarray:
    """Run the scripted controller for ``robot`` (by descriptor name) from ``x0``: states ``(T+1, n)``.

    ``system`` reuses an open simulation (it is reset to ``x0``); ``steps`` defaults to the
    horizon of the robot's reference spec (45 for firefighting, 30 for unicycle).
    """
    if robot.name not in PLANS:
        raise KeyError(f"no reference controller for robot {robot.name!r} (known: {', '.join(PLANS)})")
    make_plan, default_steps = PLANS[robot.name]
    own = system is None
    system = robot.make_system() if own else system
    try:
        controller = make_plan(robot, x0)
        x = system.reset(np.asarray(x0, dtype=np.float64))
        states = [x]
        for _ in range(default_steps if steps is None else steps):
            x = system.step(controller(x))
            states.append(x)
        return np.stack(states)
    finally:
        if own:
            system.close()
