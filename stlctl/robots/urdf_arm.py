"""Any fixed-base arm from its URDF in PyBullet (DIRECT mode): ``system: urdf``.

State ``x = (q_1..q_n, dq_1..dq_n)`` for the descriptor's ``joints`` (rad or m, and their rates),
control ``u`` (one per joint), held for one control period ``dt`` = ``substeps`` physics steps.

``control: torque`` (default): at every physics substep of length ``h = dt / substeps`` the motors
apply ``tau = g(q) + clip(u, u_low, u_high)``, where ``g(q)`` = ``calculateInverseDynamics(q,
dq=0, ddq=0)`` is the gravity torque at the current angles. Velocity terms are left out on
purpose: with them the "compensation" turns into a Coriolis feed-forward that reached thousands
of N*m under random inputs (Baxter). The total is not clipped to the URDF effort limits unless
``params.total_torque: clip_to_effort``: the box bounds the input added to gravity compensation
(as in Liu et al.), and clipping would make some reachable postures impossible to hold.

``control: velocity``: ``u`` is a joint velocity target for PyBullet's velocity motors, whose
force is bounded by the URDF effort limits (they hold the arm against gravity themselves). A joint
whose URDF gives no effort limit (PyBullet reads 0, which would be a motor without force) gets
``UNLIMITED_FORCE``; so do the position motors of held joints, and ``clip_to_effort`` leaves its
torque unclipped.

Joint limits are PyBullet's: it enforces the URDF's lower/upper limits of revolute and prismatic
joints with limit constraints; the initial states are checked against them when the descriptor
loads. Joint damping (the descriptor's ``joint_damping``, else each joint's URDF value) is set on
every controlled joint with ``changeDynamics``; PyBullet applies it explicitly, which is stable
only for ``h < 2 I / c`` (the lightest link's inertia I), so light wrists need fast physics
(``stlctl check`` and ``train`` warn otherwise: :mod:`stlctl.robots.urdf_stability`).
Link linear/angular damping is zeroed and PyBullet's default velocity motors are disabled in
torque mode, so damping and the applied torque are the only non-conservative forces. Movable
joints that are not controlled are held by position motors at ``params.hold`` (default 0).
"""

from __future__ import annotations

import re
import tempfile
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import pybullet as pb

from stlctl.robots import urdf_descriptor as ud
from stlctl.robots.arm_scene import build_scene, render_scene
from stlctl.robots.errors import DescriptorError
from stlctl.robots.signals import MapContext
from stlctl.robots.system import SignalMap, System, direct_client, quiet_stdout, register_system
from stlctl.robots.urdf_values import pybullet_name

UNLIMITED_FORCE = 1e4  # N*m (N for prismatic joints): a motor's force where the URDF has no effort limit


def motor_forces(effort: np.ndarray) -> np.ndarray:
    """The URDF's effort limits, with ``UNLIMITED_FORCE`` where there is none (0, missing, inf)."""
    return np.where(np.isfinite(effort) & (effort > 0), effort, UNLIMITED_FORCE)


@register_system("urdf")
class UrdfArm(System):
    """One PyBullet client per instance, so several arms can be simulated side by side."""

    descriptor_keys: ClassVar[tuple[str, ...]] = ud.URDF_KEYS

    @classmethod
    def validate_extra(cls, ctx: MapContext) -> dict[str, Any]:
        return ud.validate_extra(ctx)

    @classmethod
    def descriptor_signal_maps(cls, ctx: MapContext) -> dict[str, SignalMap]:
        return dict(ud.SIGNAL_MAPS)

    @classmethod
    def check_descriptor(cls, robot: Any) -> None:
        ud.check_descriptor(robot)

    def __init__(self, robot: Any) -> None:
        super().__init__(robot)
        ex, params = robot.extra, dict(robot.params)
        self.substeps = int(robot.substeps)
        self.h = self.dt / self.substeps
        self.velocity_mode = ex["control"] == "velocity"
        self.clip_effort = str(params.get("total_torque", "none")) == "clip_to_effort"
        self.kinematics = ex["kinematics"]
        self._pc = c = direct_client()
        c.setTimeStep(self.h)
        base = ex["base"]
        # PyBullet's inverse dynamics works in the base frame and ignores the base's orientation: a
        # tilted or ceiling-mounted arm got the gravity torques of an upright one (it drifted at u = 0).
        # g(q) is computed with gravity expressed in the base frame, which equals the world's unless
        # the base rolls or pitches.
        self.gravity = np.array([0.0, 0.0, -float(params.get("gravity", 9.81))])
        rot = np.array(c.getMatrixFromQuaternion(c.getQuaternionFromEuler(base["rpy"]))).reshape(3, 3)
        self.gravity_base = rot.T @ self.gravity
        self.tilted = not np.allclose(self.gravity_base, self.gravity, rtol=0.0, atol=1e-12)
        c.setGravity(*self.gravity)
        # PyBullet's warnings (bad inertias, missing meshes) go to a log, not to stdout, where they broke
        # --json output; if the file does not load, they say why
        with tempfile.TemporaryFile() as log:
            try:
                with quiet_stdout(sink=log.fileno()):
                    self.arm = c.loadURDF(str(ex["urdf"]), base["position"], c.getQuaternionFromEuler(base["rpy"]),
                                          useFixedBase=True, flags=pb.URDF_USE_INERTIA_FROM_FILE)
            except pb.error as exc:
                self.close()
                log.seek(0)
                text = re.sub(r"b3(?:Warning|Error)\[[^\]]*\]:?", " ", log.read().decode(errors="replace"))
                said = " ".join(text.split())
                raise DescriptorError(robot.path, "urdf", f"PyBullet cannot load {ex['urdf']}: {exc}"
                                      + (f" ({said[:300]})" if said else "")) from None
        infos = [c.getJointInfo(self.arm, j) for j in range(c.getNumJoints(self.arm))]
        index = {pybullet_name(i[1]): i[0] for i in infos}
        self.links = {pybullet_name(i[12]): i[0] for i in infos}
        # inverse dynamics and the mass matrix take every movable joint, in PyBullet's order
        self.dofs = [i[0] for i in infos if i[2] != pb.JOINT_FIXED]
        self.joints = [index[name] for name in ex["joints"]]
        self.cols = [self.dofs.index(j) for j in self.joints]
        self.n = len(self.joints)
        info = [infos[j] for j in self.joints]
        self.q_low, self.q_high = np.array([i[8] for i in info]), np.array([i[9] for i in info])
        effort = np.array([i[10] for i in info])
        self.effort = motor_forces(effort)  # velocity motors
        self.effort_limit = np.where(effort > 0, effort, np.inf)  # clip_to_effort: no limit, no clipping
        urdf_damping = np.array([i[6] for i in info])
        d = ex["joint_damping"]
        self.damping = urdf_damping if d is None else np.full(self.n, float(d))
        c.changeDynamics(self.arm, -1, linearDamping=0.0, angularDamping=0.0)
        for j, dj in zip(self.joints, self.damping, strict=True):
            c.changeDynamics(self.arm, j, jointDamping=float(dj), linearDamping=0.0, angularDamping=0.0)
        # Default velocity motors would act as a brake; force 0 turns them off for TORQUE_CONTROL.
        c.setJointMotorControlArray(self.arm, self.joints, pb.VELOCITY_CONTROL, forces=[0.0] * self.n)
        model = self.kinematics.model  # held at the value the torch kinematics uses (clamped into the limits)
        self.held = [(index[name], self.kinematics.held_value(model.joint(name))) for name in self.kinematics.held]
        for j, value in self.held:
            c.resetJointState(self.arm, j, value)
            c.setJointMotorControl2(self.arm, j, pb.POSITION_CONTROL, targetPosition=value,
                                    force=float(motor_forces(np.array([infos[j][10]]))[0]))
        self.scene_bodies = build_scene(c, self.arm, dict(robot.scene))
        self.reset(np.concatenate([np.clip(np.zeros(self.n), self.q_low, self.q_high), np.zeros(self.n)]))

    # ------------------------------------------------------------------ dynamics
    def state(self) -> np.ndarray:
        js = self._pc.getJointStates(self.arm, self.joints)
        return np.array([s[0] for s in js] + [s[1] for s in js])

    def reset(self, x0: np.ndarray) -> np.ndarray:
        x0 = np.asarray(x0, dtype=np.float64)
        if x0.shape != (2 * self.n,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"{self.robot.name}: expected a finite state of shape ({2 * self.n},), got {x0.shape}")
        for j, q, dq in zip(self.joints, x0[:self.n], x0[self.n:], strict=True):
            self._pc.resetJointState(self.arm, j, float(q), float(dq))
        for j, value in self.held:
            self._pc.resetJointState(self.arm, j, value, 0.0)
        return self.state()

    def _all_q(self, q: np.ndarray) -> list[float]:
        full = [s[0] for s in self._pc.getJointStates(self.arm, self.dofs)]
        for col, v in zip(self.cols, q, strict=True):
            full[col] = float(v)
        return full

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """``g(q)``: joint torques that hold ``q`` at rest (inverse dynamics, dq = ddq = 0)."""
        zero = [0.0] * len(self.dofs)
        if self.tilted:
            self._pc.setGravity(*self.gravity_base)
        try:
            return np.array(self._pc.calculateInverseDynamics(self.arm, self._all_q(q), zero, zero))[self.cols]
        finally:
            if self.tilted:
                self._pc.setGravity(*self.gravity)

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        """The controlled joints' block of the joint-space inertia matrix at ``q``."""
        m = np.array(self._pc.calculateMassMatrix(self.arm, self._all_q(q)))
        return m[np.ix_(self.cols, self.cols)]

    def step(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (self.n,) or not np.all(np.isfinite(u)):
            raise ValueError(f"{self.robot.name}: expected a finite control of shape ({self.n},), got {u.shape}")
        u = self.clip(u)
        # Hot loop: raw pybullet calls with an explicit client id (the BulletClient wrapper costs
        # about 2 us per call, a quarter of a substep).
        cid, arm, joints, dofs, cols = self._pc._client, self.arm, self.joints, self.dofs, self.cols
        if self.velocity_mode:
            pb.setJointMotorControlArray(arm, joints, pb.VELOCITY_CONTROL, targetVelocities=u.tolist(),
                                         forces=self.effort.tolist(), physicsClientId=cid)
            for _ in range(self.substeps):
                pb.stepSimulation(physicsClientId=cid)
            return self.state()
        zero = [0.0] * len(dofs)
        lim = self.effort_limit if self.clip_effort else np.full(self.n, np.inf)
        tilted, g_base, g_world = self.tilted, self.gravity_base.tolist(), self.gravity.tolist()
        for _ in range(self.substeps):
            q = [s[0] for s in pb.getJointStates(arm, dofs, physicsClientId=cid)]
            if tilted:  # see __init__: inverse dynamics in the base frame, then the world's gravity again
                pb.setGravity(*g_base, physicsClientId=cid)
            g = np.asarray(pb.calculateInverseDynamics(arm, q, zero, zero, physicsClientId=cid))[cols]
            if tilted:
                pb.setGravity(*g_world, physicsClientId=cid)
            tau = np.clip(g + u, -lim, lim)
            pb.setJointMotorControlArray(arm, joints, pb.TORQUE_CONTROL, forces=tau.tolist(), physicsClientId=cid)
            pb.stepSimulation(physicsClientId=cid)
        return self.state()

    def link_pose_sim(self, link: str) -> tuple[np.ndarray, np.ndarray]:
        """PyBullet's frame of ``link`` (world position, 3x3 rotation) at the current state."""
        s = self._pc.getLinkState(self.arm, self.links[link], computeForwardKinematics=True)
        return np.array(s[4]), np.array(self._pc.getMatrixFromQuaternion(s[5])).reshape(3, 3)

    # ------------------------------------------------------------------ output
    def render(self, path: Path, regions: list[Any] | None = None, width: int = 960, height: int = 720) -> Path:
        """PNG of arm, scene and spec regions (see :func:`stlctl.robots.arm_scene.render_scene`)."""
        points = [self.link_pose_sim(link)[0] for link in self.links]
        return render_scene(self._pc, dict(self.robot.scene), path, regions, width, height, points)

    def close(self) -> None:
        # Without close() the BulletClient disconnects when it is garbage-collected.
        if self._pc is not None:
            self._pc.disconnect()
            self._pc = None
