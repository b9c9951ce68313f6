"""Scripted reference for the Baxter pick-and-place spec (phi_1): the arc path of the paper's task.

The controller is the generic one of :mod:`reference.arm` (resolved rates on the torch FK
Jacobian, computed torque with PyBullet's mass matrix); only the tool path is Baxter's:
start -> pick (minimum-jerk line), hold, an arc over the obstacle ball in the y-z plane to place,
hold. The null space of the task (2 redundant joints) is pulled toward the paper's q0.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from reference.arm import minjerk
from reference.arm import run_reference as run_arm

PICK = np.array([0.70, 0.55, -0.07])     # centre of the spec's pick box
PLACE = np.array([0.70, 0.10, -0.07])    # centre of the place box
ARC_HEIGHT = 0.20                        # apex 0.185 m from the ball centre (radius 0.10)
# The paper's q0: the posture that the task's null space (2 redundant joints) is pulled toward.
Q_NOMINAL = np.array([-0.6, -0.75, 0.0, 0.75, 0.0, 1.46, 0.0])
# Schedule in seconds: reach pick, leave pick, reach place (horizon 6 s).
T_PICK, T_LEAVE, T_PLACE, HORIZON = 1.5, 2.5, 4.5, 6.0


def tool_path(t: float, start: np.ndarray) -> np.ndarray:
    """Desired tool position at time ``t`` (s) given the tool position at t = 0."""
    if t <= T_PICK:
        return start + minjerk(t / T_PICK) * (PICK - start)
    if t <= T_LEAVE:
        return PICK.copy()
    if t <= T_PLACE:
        s = minjerk((t - T_LEAVE) / (T_PLACE - T_LEAVE))
        mid_y = 0.5 * (PICK[1] + PLACE[1])
        half = 0.5 * (PICK[1] - PLACE[1])
        z = PICK[2] + (PLACE[2] - PICK[2]) * s + ARC_HEIGHT * np.sin(np.pi * s)
        return np.array([PICK[0] + (PLACE[0] - PICK[0]) * s, mid_y + half * np.cos(np.pi * s), z])
    return PLACE.copy()


def run_reference(system: Any, x0: np.ndarray, horizon_s: float = HORIZON) -> np.ndarray:
    """Simulate the scripted controller from ``x0`` on a Baxter system; states ``(T+1, 14)``."""
    return run_arm(system, x0, tool_path, horizon_s, Q_NOMINAL)
