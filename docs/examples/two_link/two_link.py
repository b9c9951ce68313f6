"""A planar two-link arm, written outside stlctl: the "Bring your own robot" example (docs/robots.md).

The arm moves in a horizontal plane (no gravity), both joints torque-driven, with viscous joint
damping. The dynamics are the textbook rigid two-link manipulator with uniform rods,

    M(q) ddq + c(q, dq) + b dq = tau,

integrated with classical Runge-Kutta (RK4) over ``substeps`` sub-intervals of each control
period ``dt``, the torque held constant (zero-order hold). stlctl never sees these equations: it
only calls ``reset`` and ``step``, and learns a model from the runs.

The one thing stlctl does read is ``signal_maps``: the tip position as a torch function of the
state (forward kinematics), so a spec can say ``tip in goal`` and gradients flow through it.
"""

from __future__ import annotations

import numpy as np
import torch

DEFAULTS = {"l1": 0.5, "l2": 0.4, "m1": 1.0, "m2": 0.8, "damping": 0.5}


class TwoLinkArm:
    """State ``[q1, q2, dq1, dq2]`` (rad, rad/s); control ``[tau1, tau2]`` (N m)."""

    def __init__(self, robot) -> None:  # robot: stlctl's validated descriptor (dt, substeps, params)
        p = {**DEFAULTS, **robot.params}
        self.l1, self.l2, self.m1, self.m2, self.b = (float(p[k]) for k in ("l1", "l2", "m1", "m2", "damping"))
        self.h = robot.dt / robot.substeps
        self.substeps = robot.substeps
        self.x = np.zeros(4)

    @classmethod
    def check_descriptor(cls, robot) -> None:
        """Optional: reject descriptors this class cannot run (stlctl calls it when the YAML loads)."""
        from stlctl.robots.descriptor import DescriptorError

        if robot.n_state != 4 or robot.n_control != 2:
            raise DescriptorError(robot.path, "state", "the two-link arm has 4 states and 2 controls")
        unknown = sorted(set(robot.params) - set(DEFAULTS))
        if unknown:
            raise DescriptorError(robot.path, f"params.{unknown[0]}", f"unknown (known: {', '.join(DEFAULTS)})")

    def reset(self, x0: np.ndarray) -> None:
        self.x = np.array(x0, dtype=np.float64)

    def step(self, u: np.ndarray) -> np.ndarray:
        for _ in range(self.substeps):  # RK4, torque held over the control period
            k1 = self._f(self.x, u)
            k2 = self._f(self.x + self.h / 2 * k1, u)
            k3 = self._f(self.x + self.h / 2 * k2, u)
            k4 = self._f(self.x + self.h * k3, u)
            self.x = self.x + self.h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        return self.x.copy()

    def close(self) -> None:
        pass

    def _f(self, x: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """``dx/dt`` of the rigid two-link arm with uniform rods (centres of mass at mid-link)."""
        q2, dq1, dq2 = x[1], x[2], x[3]
        l1, m1, m2 = self.l1, self.m1, self.m2
        c1, c2 = l1 / 2, self.l2 / 2
        i1, i2 = m1 * l1**2 / 12, m2 * self.l2**2 / 12
        cos2, h = np.cos(q2), m2 * l1 * c2 * np.sin(q2)
        m11 = m1 * c1**2 + i1 + m2 * (l1**2 + c2**2 + 2 * l1 * c2 * cos2) + i2
        m12 = m2 * (c2**2 + l1 * c2 * cos2) + i2
        m22 = m2 * c2**2 + i2
        coriolis = np.array([-h * (2 * dq1 * dq2 + dq2**2), h * dq1**2])
        rhs = np.asarray(tau, dtype=np.float64) - coriolis - self.b * x[2:]
        ddq = np.linalg.solve(np.array([[m11, m12], [m12, m22]]), rhs)
        return np.concatenate([x[2:], ddq])

    @staticmethod
    def signal_maps(params: dict) -> dict:
        """Signals a spec may read besides state slices: ``tip`` (x, y) in metres, in torch."""
        l1 = float(params.get("l1", DEFAULTS["l1"]))
        l2 = float(params.get("l2", DEFAULTS["l2"]))

        def tip(states: torch.Tensor) -> torch.Tensor:
            q1, q12 = states[..., 0], states[..., 0] + states[..., 1]
            return torch.stack([l1 * torch.cos(q1) + l2 * torch.cos(q12),
                                l1 * torch.sin(q1) + l2 * torch.sin(q12)], dim=-1)

        return {"tip": (2, tip)}

    def render(self, path, regions, width: int, height: int) -> None:
        """Optional: a top view of the arm and the spec's regions (for ``stlctl robots show``)."""
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        q1, q2 = self.x[0], self.x[1]
        pts = np.array([[0.0, 0.0], [self.l1 * np.cos(q1), self.l1 * np.sin(q1)]])
        pts = np.vstack([pts, pts[1] + self.l2 * np.array([np.cos(q1 + q2), np.sin(q1 + q2)])])
        fig, ax = plt.subplots(figsize=(width / 100, height / 100), dpi=100)
        for i, r in enumerate(regions):
            style = {"alpha": 0.4, "label": r.name, "color": f"C{i}"}
            if r.kind == "ball":
                ax.add_patch(plt.Circle(r.center, r.radius, **style))
            else:
                ax.add_patch(plt.Rectangle(r.lo, r.hi[0] - r.lo[0], r.hi[1] - r.lo[1], **style))
        ax.plot(pts[:, 0], pts[:, 1], "-o", color="k", lw=3)
        ax.set_aspect("equal")
        ax.set_xlim(-1, 1)
        ax.set_ylim(-0.5, 1.1)
        ax.legend(loc="lower left")
        fig.savefig(path)
        plt.close(fig)
