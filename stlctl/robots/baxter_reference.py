"""Scripted reference controller for the Baxter pick-and-place spec (a test fixture).

It proves that ``specs/baxter_pick_place.stl`` is satisfiable in this simulator; it is not the
product (the product learns a controller from transitions). It uses the model freely:

* a Cartesian path of the tool point: start -> pick (minimum-jerk line), hold, an arc over the
  obstacle ball in the y-z plane to place, hold;
* resolved rates: the joint velocity ``qd_des`` that makes the 5-vector
  ``y(q) = (p(q), z_x(q), z_y(q))`` (tool position and the horizontal part of the gripper axis)
  move by ``(p_des(t+dt) - p, -k_o z_xy)`` in one step, by damped least squares on the torch FK
  Jacobian ``J = dy/dq``, ``qd = J^T (J J^T + lam^2 I)^-1 dy/dt``, plus a pull toward the paper's
  q0 in the null space of ``J`` (the arm has 2 redundant degrees of freedom for this task);
* computed torque with PyBullet's mass matrix ``M(q)`` so that the joint velocity at the end of
  the step is ``qd_des``. For the model ``M qdd = u - c qd`` (gravity is compensated by the
  system, c = joint damping) under a held ``u`` the exact answer is
  ``u = c (I - E)^-1 (qd_des - E qd)`` with ``E = expm(-c M^-1 dt)``; for slow joints it is the
  textbook ``u = M (qd_des - qd) / dt + c qd_des``, and for the damping-dominated wrist
  (``M / c`` is about 1 ms) it is ``c qd_des``, which the textbook form underestimates 200-fold.
  ``u`` is then clipped to the control box.
"""

from __future__ import annotations

from typing import Any

import numpy as np
import torch

from stlctl.robots.baxter_kinematics import tool_pose

PICK = np.array([0.70, 0.55, -0.07])     # centre of the spec's pick box
PLACE = np.array([0.70, 0.10, -0.07])    # centre of the place box
ARC_HEIGHT = 0.20                        # apex 0.185 m from the ball centre (radius 0.10)
# The paper's q0: the posture that the task's null space (2 redundant joints) is pulled toward.
Q_NOMINAL = np.array([-0.6, -0.75, 0.0, 0.75, 0.0, 1.46, 0.0])
# Schedule in seconds: reach pick, leave pick, reach place (horizon 6 s).
T_PICK, T_LEAVE, T_PLACE, HORIZON = 1.5, 2.5, 4.5, 6.0


def _minjerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10.0 - 15.0 * s + 6.0 * s * s)


def tool_path(t: float, start: np.ndarray) -> np.ndarray:
    """Desired tool position at time ``t`` (s) given the tool position at t = 0."""
    if t <= T_PICK:
        return start + _minjerk(t / T_PICK) * (PICK - start)
    if t <= T_LEAVE:
        return PICK.copy()
    if t <= T_PLACE:
        s = _minjerk((t - T_LEAVE) / (T_PLACE - T_LEAVE))
        mid_y = 0.5 * (PICK[1] + PLACE[1])
        half = 0.5 * (PICK[1] - PLACE[1])
        z = PICK[2] + (PLACE[2] - PICK[2]) * s + ARC_HEIGHT * np.sin(np.pi * s)
        return np.array([PICK[0] + (PLACE[0] - PICK[0]) * s, mid_y + half * np.cos(np.pi * s), z])
    return PLACE.copy()


def _task(q: torch.Tensor) -> torch.Tensor:
    pos, rot = tool_pose(q)
    return torch.cat((pos, rot[:, 2][:2]))


def resolved_rate(q: np.ndarray, p_next: np.ndarray, dt: float, q_rest: np.ndarray = Q_NOMINAL,
                  k_orient: float = 0.5, lam: float = 0.05, k_null: float = 0.5) -> np.ndarray:
    """Joint velocity ``qd`` moving the tool to ``p_next`` in ``dt`` and the gripper axis toward down;
    in the null space of the task it moves a fraction ``k_null`` of the way to posture ``q_rest``."""
    qt = torch.as_tensor(q, dtype=torch.float64)
    y = _task(qt).numpy()
    jac = torch.autograd.functional.jacobian(_task, qt, vectorize=True).numpy()  # (5, 7)
    dy = np.concatenate((p_next - y[:3], -k_orient * y[3:])) / dt
    jjt = jac @ jac.T + lam**2 * np.eye(5)
    pinv = jac.T @ np.linalg.inv(jjt)
    null = np.eye(7) - pinv @ jac
    return pinv @ dy + null @ (k_null * (q_rest - q) / dt)


def velocity_torque(m: np.ndarray, qd: np.ndarray, qd_des: np.ndarray, damping: float,
                    dt: float) -> np.ndarray:
    """Held torque taking ``M qdd = u - c qd`` from ``qd`` to ``qd_des`` in ``dt`` (see module doc)."""
    lam, vec = np.linalg.eigh(m)                      # M = V diag(lam) V^T, so c M^-1 = V diag(c/lam) V^T
    e = np.exp(-damping * dt / lam)
    to_eig = vec.T
    target = to_eig @ qd_des - e * (to_eig @ qd)       # (qd_des - E qd) in the eigenbasis
    return damping * (vec @ (target / (1.0 - e)))


def run_reference(robot: Any, x0: np.ndarray, horizon_s: float = HORIZON) -> np.ndarray:
    """Simulate the scripted controller from ``x0``; returns the states ``(T+1, 14)``.

    ``robot`` is a :class:`~stlctl.robots.baxter.BaxterArm` or a RobotSpec (a system is made and
    closed here).
    """
    own = not hasattr(robot, "step")
    system = robot.make_system() if own else robot
    try:
        dt = system.dt
        steps = int(round(horizon_s / dt))
        damping = float(system.robot.params.get("joint_damping", 0.7))
        x = system.reset(np.asarray(x0, dtype=np.float64))
        start = tool_pose(torch.as_tensor(x[:7], dtype=torch.float64))[0].numpy()
        states = [x]
        for k in range(steps):
            q, qd = x[:7], x[7:]
            qd_des = resolved_rate(q, tool_path((k + 1) * dt, start), dt)
            u = velocity_torque(system.mass_matrix(q), qd, qd_des, damping, dt)
            x = system.step(system.clip(u))
            states.append(x)
        return np.stack(states)
    finally:
        if own:
            system.close()
