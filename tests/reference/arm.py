"""Scripted reference controller for ``system: urdf`` arms (a test fixture, not the product).

It proves that a shipped arm spec is satisfiable in the simulator; it uses the model freely:

* a Cartesian path of the tool point through timed waypoints, minimum-jerk between consecutive
  ones (so it stops at each; a waypoint above an obstacle makes an arc over it);
* resolved rates: the joint velocity ``qd_des`` that makes the 5-vector
  ``y(q) = (p(q), z_x(q), z_y(q))`` (tool point and the horizontal part of the tool axis) move by
  ``(p_des(t+dt) - p, -k_o z_xy)`` in one step, by damped least squares on the torch FK Jacobian
  ``J = dy/dq``, ``qd = J^T (J J^T + lam^2 I)^-1 dy/dt``, plus a pull toward a nominal posture in
  the null space of ``J`` (7 joints, 5 task coordinates);
* computed torque with PyBullet's mass matrix ``M(q)`` so that the joint velocity at the end of
  the step is ``qd_des``: for the model ``M qdd = u - C qd`` (gravity is compensated by the
  system, ``C`` = diagonal joint damping) under a held ``u``,
  ``qd(dt) = E qd + Phi M^-1 u`` with ``E = expm(-A dt)``, ``Phi = int_0^dt expm(-A s) ds`` and
  ``A = M^-1 C``, so ``u = M Phi^-1 (qd_des - E qd)``. For slow joints this is the textbook
  ``M (qd_des - qd) / dt + C qd_des``; for a damping-dominated wrist (``M / c`` ~ 1 ms) it is
  ``C qd_des``, which the textbook form underestimates 200-fold. ``u`` is clipped to the box.

The tool point and axis are read from the descriptor's ``p`` and ``tilt`` signals
(``link_position`` / ``link_tilt``), so the same code drives every shipped arm.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import numpy as np
import scipy.linalg
import torch
import yaml


def minjerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def waypoint_path(t: float, waypoints: Sequence[tuple[float, np.ndarray]]) -> np.ndarray:
    """Position at time ``t`` on minimum-jerk segments through ``(time, point)`` waypoints."""
    if t <= waypoints[0][0]:
        return np.asarray(waypoints[0][1], dtype=float)
    for (t0, a), (t1, b) in zip(waypoints[:-1], waypoints[1:], strict=True):
        if t <= t1:
            s = minjerk((t - t0) / (t1 - t0)) if t1 > t0 else 1.0
            return np.asarray(a, dtype=float) + s * (np.asarray(b, dtype=float) - np.asarray(a, dtype=float))
    return np.asarray(waypoints[-1][1], dtype=float)


class ToolTask:
    """``y(q) = (p, z_x, z_y)`` of the descriptor's tool point and tilt axis, with its Jacobian."""

    def __init__(self, robot: Any) -> None:
        sigs = yaml.safe_load(robot.path.read_text())["signals"]
        self.kin = robot.extra["kinematics"]
        self.p_link, self.offset = sigs["p"]["link"], torch.tensor(sigs["p"].get("offset", [0.0, 0.0, 0.0]),
                                                                   dtype=torch.float64)
        self.z_link = sigs["tilt"]["link"]
        axis = torch.tensor(sigs["tilt"].get("axis", [0.0, 0.0, 1.0]), dtype=torch.float64)
        self.axis = axis / axis.norm()

    def point(self, q: torch.Tensor) -> torch.Tensor:
        pos, rot = self.kin.link_pose(q, self.p_link)
        return pos + rot @ self.offset

    def y(self, q: torch.Tensor) -> torch.Tensor:
        z = self.kin.link_pose(q, self.z_link)[1] @ self.axis
        return torch.cat((self.point(q), z[:2]))

    def rates(self, q: np.ndarray, p_next: np.ndarray, dt: float, q_rest: np.ndarray,
              k_orient: float = 0.5, lam: float = 0.05, k_null: float = 0.5) -> np.ndarray:
        """Joint velocity moving the tool to ``p_next`` in ``dt`` and its axis toward down; a
        fraction ``k_null`` of the way to ``q_rest`` in the task's null space."""
        qt = torch.as_tensor(q, dtype=torch.float64)
        y = self.y(qt).numpy()
        jac = torch.autograd.functional.jacobian(self.y, qt, vectorize=True).numpy()  # (5, n)
        dy = np.concatenate((p_next - y[:3], -k_orient * y[3:])) / dt
        pinv = jac.T @ np.linalg.inv(jac @ jac.T + lam**2 * np.eye(5))
        null = np.eye(len(q)) - pinv @ jac
        return pinv @ dy + null @ (k_null * (q_rest - q) / dt)


def velocity_torque(m: np.ndarray, qd: np.ndarray, qd_des: np.ndarray, damping: np.ndarray,
                    dt: float) -> np.ndarray:
    """Held torque taking ``M qdd = u - C qd`` from ``qd`` to ``qd_des`` in ``dt`` (module doc)."""
    n = len(qd)
    a = np.linalg.solve(m, np.diag(damping))
    block = np.zeros((2 * n, 2 * n))  # expm([[-A, I], [0, 0]] dt) = [[E, Phi], [0, I]]
    block[:n, :n], block[:n, n:] = -a * dt, np.eye(n) * dt
    ex = scipy.linalg.expm(block)
    e, phi = ex[:n, :n], ex[:n, n:]
    return m @ np.linalg.solve(phi, qd_des - e @ qd)


def run_reference(system: Any, x0: np.ndarray, path: Callable[[float, np.ndarray], np.ndarray], horizon_s: float,
                  q_rest: np.ndarray) -> np.ndarray:
    """Simulate the controller from ``x0``; ``path(t, start)`` is the tool point wanted at time ``t``
    given the tool point at t = 0 (see :func:`waypoints`). Returns the states ``(T+1, 2n)``."""
    task = ToolTask(system.robot)
    dt, n = system.dt, system.n
    x = system.reset(np.asarray(x0, dtype=np.float64))
    start = task.point(torch.as_tensor(x[:n], dtype=torch.float64)).numpy()
    states = [x]
    for k in range(int(round(horizon_s / dt))):
        q, qd = x[:n], x[n:]
        qd_des = task.rates(q, path((k + 1) * dt, start), dt, q_rest)
        u = velocity_torque(system.mass_matrix(q), qd, qd_des, system.damping, dt)
        x = system.step(system.clip(u))
        states.append(x)
    return np.stack(states)


def waypoints(points: Sequence[tuple[float, Any]]) -> Callable[[float, np.ndarray], np.ndarray]:
    """A path through timed waypoints; ``None`` as a point stands for the tool's start."""

    def path(t: float, start: np.ndarray) -> np.ndarray:
        return waypoint_path(t, [(tk, start if p is None else np.asarray(p, dtype=float)) for tk, p in points])

    return path
