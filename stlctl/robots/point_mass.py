"""A planar point mass: the smallest, fastest system, for tests and examples.

State ``x = [px, py, vx, vy]``, control ``u = [ax, ay]`` (clipped to the descriptor's box), held
constant over the control period ``dt`` (zero-order hold). The double integrator is integrated
exactly, so there are no substeps and no integration error:

    p' = p + v dt + a dt^2 / 2,        v' = v + a dt

i.e. ``x' = A x + B u`` with ``A = [[I, dt I], [0, I]]`` and ``B = [[dt^2/2 I], [dt I]]``.
Optional ``params.damping`` c (1/s) adds linear drag ``dv/dt = a - c v``, also integrated exactly.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from stlctl.robots.descriptor import DescriptorError
from stlctl.robots.descriptor_io import first_unknown
from stlctl.robots.system import System, register_system


def transition_matrices(dt: float, damping: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
    """Exact ZOH discretisation ``(A, B)`` of ``dp = v, dv = a - c v`` over ``dt``."""
    # In terms of s = c dt: pv = va = dt (1 - e^-s) / s, pa = dt^2 (s - 1 + e^-s) / s^2. Written as
    # (1 - e) / c and (dt - pv) / c they cancel catastrophically for small s (c = 1e-9 gave pa = -20.7
    # instead of dt^2 / 2 = 0.031): expm1, and the series of the second below s = 1e-3 (error < s^5 / 5040).
    s = damping * dt
    if s > 0.0:
        one_minus_e = -math.expm1(-s)
        pv = va = dt * one_minus_e / s                     # p gains pv * v0; response of v to a constant a
        vv = math.exp(-s)                                  # v decays to vv * v0
        k = (1.0 - one_minus_e / s) / s if s >= 1e-3 else 0.5 - s / 6 + s**2 / 24 - s**3 / 120 + s**4 / 720
        pa = dt * dt * k                                   # response of p to a constant a
    else:
        pv, vv, pa, va = dt, 1.0, dt * dt / 2, dt
    eye = np.eye(2)
    a = np.block([[eye, pv * eye], [np.zeros((2, 2)), vv * eye]])
    b = np.vstack([pa * eye, va * eye])
    return a, b


@register_system("point_mass")
class PointMass(System):
    """Exact double integrator in the plane; ``reset``/``step`` cost a few microseconds."""

    def __init__(self, robot: Any) -> None:
        super().__init__(robot)
        self.a, self.b = transition_matrices(self.dt, self.check_descriptor(robot))
        self.x = np.zeros(4)

    @classmethod
    def check_descriptor(cls, robot: Any) -> float:
        """Validate sizes and ``params``; returns the damping."""
        if robot.n_state != 4:
            raise DescriptorError(robot.path, "state",
                                  f"point_mass needs 4 states [px, py, vx, vy], got {robot.n_state}")
        if robot.n_control != 2:
            raise DescriptorError(robot.path, "controls",
                                  f"point_mass needs 2 controls [ax, ay], got {robot.n_control}")
        if not {"low", "high"} <= set(robot.init):  # else a KeyError when the first start is drawn
            raise DescriptorError(robot.path, "init", "expected {low: [...], high: [...]}")
        if (bad := first_unknown(robot.init, ("low", "high"))) is not None:  # sampled on low/high: others ignored
            raise DescriptorError(robot.path, f"init.{bad}",
                                  "unknown key for system point_mass (known: low, high)")
        unknown = sorted(set(robot.params) - {"damping"}, key=str)
        if unknown:
            raise DescriptorError(robot.path, f"params.{unknown[0]}",
                                  "unknown point_mass parameter (known: damping)")
        damping = robot.params.get("damping", 0.0)
        if not isinstance(damping, (int, float)) or isinstance(damping, bool) or damping < 0:
            raise DescriptorError(robot.path, "params.damping", f"expected a number >= 0, got {damping!r}")
        return float(damping)

    def reset(self, x0: np.ndarray) -> np.ndarray:
        x0 = np.asarray(x0, dtype=np.float64)
        if x0.shape != (4,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"point_mass state must be 4 finite numbers, got shape {x0.shape}")
        self.x = x0.copy()
        return self.x.copy()

    def step(self, u: np.ndarray) -> np.ndarray:
        u = np.minimum(np.maximum(np.asarray(u, dtype=np.float64), self.u_low), self.u_high)
        self.x = self.a @ self.x + self.b @ u
        return self.x.copy()
