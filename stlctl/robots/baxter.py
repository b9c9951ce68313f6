"""Baxter's left arm in PyBullet (DIRECT mode): joint torques on top of gravity compensation.

State ``x = (q1..q7, dq1..dq7)`` (rad, rad/s; joints left_s0 .. left_w2), control
``u = (tau1..tau7)`` (N*m), held for one control period ``dt`` = ``substeps`` physics steps.
At every physics substep of length ``h = dt / substeps`` the motors apply::

    tau = g(q) + clip(u, u_low, u_high)

where ``g(q)`` = ``calculateInverseDynamics(q, dq=0, ddq=0)`` is the gravity torque at the current
angles. Velocity terms are left out on purpose: with them the "compensation" turns into a
Coriolis feed-forward that reached thousands of N*m under random inputs.

The total is NOT clipped to the URDF effort limits by default (``params.total_torque: none``):
the paper bounds only the input added to gravity compensation, and gravity alone needs up to
56 N*m on left_s1 inside the joint limits (46.6 at q0) against a 50 N*m rating, so clipping would
make reachable postures impossible to hold and silently shrink the paper's box in a
state-dependent way (at q0 only 3.4 of the -8 N*m would remain on s1, and the scripted reference
then fails from 22 of 100 initial states instead of 0). ``clip_to_effort`` applies
``clip(g + u, -effort, effort)`` instead, like saturating motors without spring assistance.

The joints keep Rethink's viscous damping 0.7 N*m*s/rad; PyBullet applies it explicitly, which
is stable only for ``h < 2 I / c`` (I = 5.8e-4 kg*m^2 at left_w2), hence 1.2 kHz physics.
Link linear/angular damping is zeroed and PyBullet's default velocity motors are disabled, so
damping and the applied torque are the only non-conservative forces.

The scene (positions in the arm base frame, which sits ``params.base_height`` above the floor)
holds a table top, a spherical obstacle and a drawn body plane. By default the arm does not
collide with them (``scene.arm_contacts: false``): safety is the spec's job, and contact impulses
would make the transitions non-smooth for the learner. Note that the spec constrains the tool
point only, so other links (or the finger tips, 3.5 mm beyond the tool point) may pass through
the table or the ball on a run the spec calls safe; ``arm_contacts: true`` makes them collide.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as pb

from stlctl.robots import baxter_kinematics as kin  # noqa: F401 - registers the signal maps
from stlctl.robots.baxter_kinematics import JOINT_NAMES, TOOL_LINK, URDF_PATH
from stlctl.robots.system import System, direct_client, register_system

N_JOINTS = len(JOINT_NAMES)


@register_system("baxter")
class BaxterArm(System):
    """One PyBullet client per instance, so several arms can be simulated side by side."""

    def __init__(self, robot: Any) -> None:
        super().__init__(robot)
        params, scene = dict(robot.params), dict(robot.scene)
        self.substeps = int(robot.substeps)
        self.h = self.dt / self.substeps
        self.base_height = float(params.get("base_height", 0.93))
        mode = str(params.get("total_torque", "none"))
        if mode not in ("none", "clip_to_effort"):
            raise ValueError(f"baxter: params.total_torque must be none or clip_to_effort, got {mode!r}")
        self.clip_effort = mode == "clip_to_effort"
        self._pc = direct_client()
        c = self._pc
        c.setTimeStep(self.h)
        c.setGravity(0, 0, -float(params.get("gravity", 9.81)))
        self.arm = c.loadURDF(str(URDF_PATH), [0, 0, self.base_height], useFixedBase=True,
                              flags=pb.URDF_USE_INERTIA_FROM_FILE)
        links = {c.getJointInfo(self.arm, j)[12].decode(): j for j in range(c.getNumJoints(self.arm))}
        joints = {c.getJointInfo(self.arm, j)[1].decode(): j for j in range(c.getNumJoints(self.arm))}
        self.joints = [joints[name] for name in JOINT_NAMES]
        self.tool_link = links[TOOL_LINK]
        info = [c.getJointInfo(self.arm, j) for j in self.joints]
        self.q_low = np.array([i[8] for i in info])
        self.q_high = np.array([i[9] for i in info])
        self.effort = np.array([i[10] for i in info])
        damping = float(params.get("joint_damping", 0.7))
        c.changeDynamics(self.arm, -1, linearDamping=0.0, angularDamping=0.0)
        for j in self.joints:  # the URDF already says 0.7; set it again so a params override wins
            c.changeDynamics(self.arm, j, jointDamping=damping, linearDamping=0.0, angularDamping=0.0)
        # Default velocity motors would act as a brake; force 0 turns them off for TORQUE_CONTROL.
        c.setJointMotorControlArray(self.arm, self.joints, pb.VELOCITY_CONTROL, forces=[0.0] * N_JOINTS)
        self.scene_bodies = self._build_scene(scene)
        self.reset(np.zeros(2 * N_JOINTS))

    # ------------------------------------------------------------------ scene
    def _world(self, xyz: Any) -> list[float]:
        x = [float(v) for v in xyz]
        return [x[0], x[1], x[2] + self.base_height]

    def _body(self, shape: int, pos: list[float], rgba: list[float], collide: bool, **size: Any) -> int:
        c = self._pc
        vis = c.createVisualShape(shape, rgbaColor=rgba, **size)
        col = c.createCollisionShape(shape, **size) if collide else -1
        return c.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col, baseVisualShapeIndex=vis,
                                 basePosition=pos)

    def _build_scene(self, scene: dict[str, Any]) -> list[int]:
        bodies, colliding = [], []
        table = scene.get("table")
        if table:
            sx, sy, sz = (float(v) for v in table.get("size", [0.913, 0.913, 0.04]))
            cx, cy = (float(v) for v in table.get("center_xy", [1.0, 0.0]))
            top = float(table["top_z"])
            colliding.append(self._body(pb.GEOM_BOX, self._world([cx, cy, top - sz / 2]),
                                        [0.55, 0.40, 0.25, 1], True, halfExtents=[sx / 2, sy / 2, sz / 2]))
            leg = top - sz + self.base_height  # column from the floor to the underside, drawn only
            bodies.append(self._body(pb.GEOM_BOX, [cx, cy, leg / 2], [0.35, 0.35, 0.35, 1], False,
                                     halfExtents=[0.04, 0.04, leg / 2]))
        obs = scene.get("obstacle")
        if obs:
            colliding.append(self._body(pb.GEOM_SPHERE, self._world(obs["center"]), [0.9, 0.55, 0.1, 1],
                                        True, radius=float(obs["radius"])))
        plane = scene.get("body_plane")
        if plane:  # the virtual wall x = const, drawn as a thin outline (TinyRenderer has no alpha)
            x, rgba = float(plane["x"]), [0.15, 0.35, 0.9, 1]
            for y, z, hy, hz in ((0.0, 0.45, 0.6, 0.004), (0.0, -0.15, 0.6, 0.004),
                                 (0.6, 0.15, 0.004, 0.3), (-0.6, 0.15, 0.004, 0.3)):
                bodies.append(self._body(pb.GEOM_BOX, self._world([x, y, z]), rgba, False,
                                         halfExtents=[0.004, hy, hz]))
        bodies.append(self._body(pb.GEOM_BOX, [0.5, 0.0, -0.005], [0.85, 0.85, 0.85, 1], False,
                                 halfExtents=[2.0, 2.0, 0.005]))  # floor, drawn only
        if not scene.get("arm_contacts", False):
            for body in colliding:
                for link in range(-1, self._pc.getNumJoints(self.arm)):
                    self._pc.setCollisionFilterPair(self.arm, body, link, -1, 0)
        return bodies + colliding

    # ------------------------------------------------------------------ dynamics
    def state(self) -> np.ndarray:
        js = self._pc.getJointStates(self.arm, self.joints)
        return np.array([s[0] for s in js] + [s[1] for s in js])

    def reset(self, x0: np.ndarray) -> np.ndarray:
        x0 = np.asarray(x0, dtype=np.float64)
        if x0.shape != (2 * N_JOINTS,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"baxter: expected a finite state of shape ({2 * N_JOINTS},), got {x0.shape}")
        for j, q, dq in zip(self.joints, x0[:N_JOINTS], x0[N_JOINTS:], strict=True):
            self._pc.resetJointState(self.arm, j, float(q), float(dq))
        return self.state()

    def gravity_torque(self, q: np.ndarray) -> np.ndarray:
        """``g(q)``: joint torques that hold ``q`` at rest (inverse dynamics, dq = ddq = 0)."""
        zero = [0.0] * N_JOINTS
        return np.array(self._pc.calculateInverseDynamics(self.arm, [float(v) for v in q], zero, zero))

    def mass_matrix(self, q: np.ndarray) -> np.ndarray:
        return np.array(self._pc.calculateMassMatrix(self.arm, [float(v) for v in q]))

    def step(self, u: np.ndarray) -> np.ndarray:
        u = np.asarray(u, dtype=np.float64)
        if u.shape != (N_JOINTS,) or not np.all(np.isfinite(u)):
            raise ValueError(f"baxter: expected a finite control of shape ({N_JOINTS},), got {u.shape}")
        u = self.clip(u)
        # Hot loop: raw pybullet calls with an explicit client id (the BulletClient wrapper costs
        # about 2 us per call, a quarter of a substep).
        cid, arm, joints, zero = self._pc._client, self.arm, self.joints, [0.0] * N_JOINTS
        lim = self.effort if self.clip_effort else np.full(N_JOINTS, np.inf)
        for _ in range(self.substeps):
            q = [s[0] for s in pb.getJointStates(arm, joints, physicsClientId=cid)]
            g = pb.calculateInverseDynamics(arm, q, zero, zero, physicsClientId=cid)
            tau = np.clip(np.add(g, u), -lim, lim)
            pb.setJointMotorControlArray(arm, joints, pb.TORQUE_CONTROL, forces=tau.tolist(),
                                         physicsClientId=cid)
            pb.stepSimulation(physicsClientId=cid)
        return self.state()

    def tool_pose_sim(self) -> tuple[np.ndarray, np.ndarray]:
        """PyBullet's tool frame (position in the arm base frame, 3x3 rotation) at the current state."""
        s = self._pc.getLinkState(self.arm, self.tool_link, computeForwardKinematics=True)
        rot = np.array(self._pc.getMatrixFromQuaternion(s[5])).reshape(3, 3)
        return np.array(s[4]) - [0.0, 0.0, self.base_height], rot

    # ------------------------------------------------------------------ output
    def render(self, path: Path, regions: list[Any] | None = None, width: int = 960,
               height: int = 720) -> Path:
        """PNG from a camera front-left of the arm; spec regions drawn as temporary visual-only bodies.

        Region bodies get alpha 0.4, which PyBullet's TinyRenderer (the only renderer in DIRECT
        mode) draws opaque; they are removed again before returning.
        """
        import matplotlib.image

        c, temp = self._pc, []
        colours = [[0.1, 0.7, 0.2, 0.4], [0.1, 0.3, 0.9, 0.4], [0.9, 0.1, 0.1, 0.4], [0.8, 0.7, 0.1, 0.4]]
        try:
            for i, reg in enumerate(regions or []):
                rgba = colours[i % len(colours)]
                if reg.kind == "box":
                    lo, hi = np.asarray(reg.lo, dtype=float), np.asarray(reg.hi, dtype=float)
                    temp.append(self._body(pb.GEOM_BOX, self._world((lo + hi) / 2), rgba, False,
                                           halfExtents=((hi - lo) / 2).tolist()))
                elif reg.kind == "ball":
                    # 2 mm larger so a region that coincides with the scene's ball is not z-fighting
                    temp.append(self._body(pb.GEOM_SPHERE, self._world(reg.center), rgba, False,
                                           radius=float(reg.radius) + 0.002))
            view = c.computeViewMatrixFromYawPitchRoll(
                cameraTargetPosition=self._world([0.45, 0.25, 0.05]), distance=2.2, yaw=125.0, pitch=-25.0,
                roll=0.0, upAxisIndex=2)
            proj = c.computeProjectionMatrixFOV(fov=50.0, aspect=width / height, nearVal=0.05, farVal=8.0)
            img = c.getCameraImage(width, height, view, proj, renderer=pb.ER_TINY_RENDERER)
            rgb = np.reshape(np.asarray(img[2], dtype=np.uint8), (height, width, 4))[..., :3]
            path = Path(path)
            path.parent.mkdir(parents=True, exist_ok=True)
            matplotlib.image.imsave(path, rgb)
            return path
        finally:
            for body in temp:
                c.removeBody(body)

    def close(self) -> None:
        # Without close() the BulletClient disconnects when it is garbage-collected.
        if self._pc is not None:
            self._pc.disconnect()
            self._pc = None


def steps_per_second(robot: Any, n: int = 60, seed: int = 0) -> float:
    """Control steps per second of wall time under uniform random controls (``robot``: spec or system)."""
    system = robot if isinstance(robot, System) else robot.make_system()
    rng = np.random.default_rng(seed)
    system.reset(system.sample_initial_state(rng))
    us = rng.uniform(system.u_low, system.u_high, size=(n, len(system.u_low)))
    start = time.perf_counter()
    for u in us:
        system.step(u)
    rate = n / (time.perf_counter() - start)
    if system is not robot:
        system.close()
    return rate
