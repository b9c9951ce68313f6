"""A fleet of iRobot Create 2 differential-drive robots on a ground plane (PyBullet, DIRECT).

Per robot k the state is ``[px, py, sin(theta), cos(theta)]`` (reference point = midpoint of the
wheel axle, theta = yaw of the body's x axis) and the control is ``[v, omega]``, clipped to the
descriptor's box. A command becomes wheel surface speeds

    v_r = v + omega * L / 2,    v_l = v - omega * L / 2      (L = 0.235 m wheel separation)

held by PyBullet velocity motors with a finite torque for the whole control period, so the
learner sees real acceleration, wheel friction and contact, not a kinematic unicycle. Bodies
collide with each other; a contact simply happens (the spec's distance terms keep them apart).

Descriptor (see robots/firefighting.yaml)::

    system: fleet
    dt: "1/3"
    substeps: 40                 # 120 Hz physics
    state: [px1, py1, s1, c1, ...]            # 4 per robot
    controls: {v1: {...}, omega1: {...}, ...}  # 2 per robot
    init:
      robots:                                  # one entry per robot
        - {region: hospital, heading_deg: [-45, 45]}   # a scene region, or box: {lo, hi}
      min_separation: 0.55                     # metres between reference points (rejection)
    scene: {arena: {lo, hi}, regions: {name: {lo, hi} | {center, radius}}}
    params: {n_robots: 3, wheel_torque: 0.3, wheel_friction: 1.0}
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pybullet as p
import torch

from stlctl.robots.descriptor import DescriptorError
from stlctl.robots.descriptor_io import first_unknown
from stlctl.robots.ground_scene import Region, parse_region, render_topdown, scene_regions
from stlctl.robots.system import SignalFn, System, direct_client, register_signal_map, register_system

URDF = Path(__file__).resolve().parent / "assets" / "create2.urdf"
WHEEL_RADIUS = 0.036        # m, create2.yaml geometry.wheel_radius
WHEEL_SEPARATION = 0.235    # m, geometry.wheel_separation
BODY_RADIUS = 0.17425       # m, geometry.footprint_radius (base_diameter / 2)
REST_Z = 0.021              # base_link origin above the ground with the wheels resting (0.036 - 0.015)
INIT_KEYS, START_KEYS = ("robots", "min_separation"), ("region", "box", "heading_deg")
DEFAULT_PARAMS = {"wheel_torque": 0.3, "wheel_friction": 1.0, "caster_friction": 0.0, "body_friction": 0.5}
_COLOURS = ((0.90, 0.20, 0.20), (0.20, 0.35, 0.90), (0.95, 0.70, 0.10), (0.20, 0.70, 0.30),
            (0.60, 0.30, 0.80))


def robot_count(robot: Any) -> int:
    """``params.n_robots`` if given, else ``len(state) / 4``; checked against state and controls."""
    n = robot.params.get("n_robots", robot.n_state // 4)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise DescriptorError(robot.path, "params.n_robots", f"expected a positive integer, got {n!r}")
    if robot.n_state != 4 * n:
        raise DescriptorError(robot.path, "state", f"a fleet of {n} needs {4 * n} states "
                              f"([px, py, sin, cos] per robot), got {robot.n_state}")
    if robot.n_control != 2 * n:
        raise DescriptorError(robot.path, "controls", f"a fleet of {n} needs {2 * n} controls "
                              f"([v, omega] per robot), got {robot.n_control}")
    return n


def _starts(robot: Any, regions: dict[str, Region], n: int) -> list[tuple[Region, float, float]]:
    """Per robot: (start region, heading low, heading high) in radians, from ``init.robots``."""
    entries = robot.init.get("robots")
    if not isinstance(entries, list) or len(entries) != n:
        got = len(entries) if isinstance(entries, list) else "none"
        raise DescriptorError(robot.path, "init.robots", f"expected a list of {n} start entries, got {got}")
    out = []
    for i, e in enumerate(entries):
        key = f"init.robots[{i}]"
        if not isinstance(e, dict) or len({"region", "box"} & set(e)) != 1:
            raise DescriptorError(robot.path, key,
                                  "expected {region: NAME} or {box: {lo, hi}}, and heading_deg")
        if (bad := first_unknown(e, START_KEYS)) is not None:  # a misspelt heading_deg would be ignored silently
            raise DescriptorError(robot.path, f"{key}.{bad}",
                                  f"unknown key (known: {', '.join(START_KEYS)})")
        if "region" in e:
            if not isinstance(e["region"], str) or e["region"] not in regions:
                raise DescriptorError(robot.path, f"{key}.region", f"unknown scene region {e['region']!r} "
                                      f"(scene.regions: {', '.join(regions) or 'none'})")
            reg = regions[e["region"]]
        else:
            reg = parse_region(robot.path, f"{key}.box", f"start{i + 1}", e["box"])
        h = e.get("heading_deg", [-180.0, 180.0])
        if (not isinstance(h, list) or len(h) != 2 or not all(isinstance(v, (int, float)) for v in h)
                or h[0] > h[1]):
            raise DescriptorError(robot.path, f"{key}.heading_deg",
                                  f"expected [low, high] degrees, low <= high; got {h!r}")
        out.append((reg, math.radians(h[0]), math.radians(h[1])))
    return out


def _rotation(q: tuple[float, ...]) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


@register_system("fleet")
class Fleet(System):
    """N Create 2 bodies in their own PyBullet DIRECT client; see the module docstring."""

    def __init__(self, robot: Any) -> None:
        super().__init__(robot)
        self.n, self.arena, self.regions, self.starts, self.min_separation, self.params = self._parse(robot)
        self.substeps = robot.substeps
        self.pb = direct_client()
        self._stepped = False
        self._build()

    @classmethod
    def check_descriptor(cls, robot: Any) -> None:
        """Validate the fleet-specific descriptor keys without starting PyBullet."""
        cls._parse(robot)

    @staticmethod
    def _parse(robot: Any) -> tuple[int, Region | None, dict[str, Region], list[tuple[Region, float, float]],
                                    float, dict[str, float]]:
        n = robot_count(robot)
        if (bad := first_unknown(robot.init, INIT_KEYS)) is not None:  # e.g. low/high, which a fleet never reads
            raise DescriptorError(robot.path, f"init.{bad}", f"unknown key for a fleet (known: {', '.join(INIT_KEYS)})")
        for i, (a, b) in enumerate(robot.sincos_pairs):  # only a heading's (sin, cos) lies on the unit circle
            if a % 4 != 2 or b != a + 1:
                raise DescriptorError(robot.path, f"structure.sincos[{i}]", f"{[a, b]} is not a robot's (sin, "
                                      f"cos) pair: those are [4k + 2, 4k + 3], k = 0..{n - 1}")
        arena, regions = scene_regions(robot)
        starts = _starts(robot, regions, n)
        sep = robot.init.get("min_separation", 2 * BODY_RADIUS + 0.05)
        if not isinstance(sep, (int, float)) or isinstance(sep, bool) or sep < 2 * BODY_RADIUS:
            raise DescriptorError(robot.path, "init.min_separation",
                                  f"expected a number >= {2 * BODY_RADIUS} (the Create 2 diameter; "
                                  f"closer bodies overlap), got {sep!r}")
        params = dict(DEFAULT_PARAMS)
        for key, value in robot.params.items():
            if key == "n_robots":
                continue
            if key not in DEFAULT_PARAMS:
                raise DescriptorError(robot.path, f"params.{key}", "unknown fleet parameter "
                                      f"(known: n_robots, {', '.join(DEFAULT_PARAMS)})")
            if not isinstance(value, (int, float)) or isinstance(value, bool) or value < 0:
                raise DescriptorError(robot.path, f"params.{key}", f"expected a number >= 0, got {value!r}")
            params[key] = float(value)
        if params["wheel_torque"] <= 0:
            raise DescriptorError(robot.path, "params.wheel_torque", "must be > 0 (N*m per wheel motor)")
        return n, arena, regions, starts, float(sep), params

    def _build(self) -> None:
        pb = self.pb
        pb.setGravity(0, 0, -9.81)
        pb.setTimeStep(self.dt / self.substeps)
        # 50 iterations with the solver's early exit: converged motors (<0.1 % speed error) at no
        # extra cost over 20; deterministic pair order so a rerun gives the identical trajectory.
        pb.setPhysicsEngineParameter(numSolverIterations=50, deterministicOverlappingPairs=1)
        self.ground = pb.createMultiBody(0, pb.createCollisionShape(p.GEOM_PLANE))
        pb.changeDynamics(self.ground, -1, lateralFriction=1.0)
        self.bodies: list[int] = []
        for k in range(self.n):
            b = pb.loadURDF(str(URDF), [0.0, 2.0 * k, REST_Z], flags=p.URDF_USE_INERTIA_FROM_FILE)
            joints = {pb.getJointInfo(b, j)[1].decode(): j for j in range(pb.getNumJoints(b))}
            self.wheels = [joints["left_wheel_joint"], joints["right_wheel_joint"]]
            for j in self.wheels:
                pb.changeDynamics(b, j, lateralFriction=self.params["wheel_friction"])
            pb.changeDynamics(b, joints["front_caster_joint"], lateralFriction=self.params["caster_friction"],
                              rollingFriction=0.0, spinningFriction=0.0)
            pb.changeDynamics(b, -1, lateralFriction=self.params["body_friction"])
            pb.changeVisualShape(b, -1, shapeIndex=0, rgbaColor=[*_COLOURS[k % len(_COLOURS)], 1.0])
            self.bodies.append(b)
        # PyBullet places a base by its centre of mass; keep the offset to report the axle midpoint.
        self.com_offset = np.asarray(pb.getDynamicsInfo(self.bodies[0], -1)[3], dtype=np.float64)
        parked = np.zeros((self.n, 4))
        parked[:, 1], parked[:, 3] = 2.0 * np.arange(self.n), 1.0  # 2 m apart, facing +x
        self.reset(parked.reshape(-1))
        self._stepped = False

    def _hold(self, targets: np.ndarray) -> None:
        torque = self.params["wheel_torque"]
        for b, (wl, wr) in zip(self.bodies, targets, strict=True):
            self.pb.setJointMotorControlArray(b, self.wheels, p.VELOCITY_CONTROL,
                                              targetVelocities=[wl, wr], forces=[torque, torque])

    def reset(self, x0: np.ndarray) -> np.ndarray:
        """Place each robot at (px, py) on the ground, yaw = atan2(s, c), at rest."""
        x0 = np.asarray(x0, dtype=np.float64)
        if x0.shape != (4 * self.n,) or not np.all(np.isfinite(x0)):
            raise ValueError(f"fleet state must be {4 * self.n} finite numbers, got shape {x0.shape}")
        if self._stepped:
            # Moving bodies does not clear PyBullet's contact cache (warm-started impulses), and
            # restoreState does not either: a step after reset then depends on the episodes before
            # it (up to 1e-4 m with 12 robots). A fresh world makes every episode start alike.
            self._stepped = False
            self.pb.resetSimulation()
            self._build()
        for b, (px, py, s, c) in zip(self.bodies, x0.reshape(self.n, 4), strict=True):
            q = self.pb.getQuaternionFromEuler([0.0, 0.0, math.atan2(s, c)])
            com = np.array([px, py, REST_Z]) + _rotation(q) @ self.com_offset
            self.pb.resetBasePositionAndOrientation(b, com.tolist(), q)
            self.pb.resetBaseVelocity(b, [0.0, 0.0, 0.0], [0.0, 0.0, 0.0])
            for j in self.wheels:
                self.pb.resetJointState(b, j, 0.0, 0.0)
        self._hold(np.zeros((self.n, 2)))
        return self.observe()

    def observe(self) -> np.ndarray:
        out = np.empty((self.n, 4))
        for k, b in enumerate(self.bodies):
            pos, q = self.pb.getBasePositionAndOrientation(b)
            rot = _rotation(q)
            origin = np.asarray(pos) - rot @ self.com_offset
            hx, hy = rot[0, 0], rot[1, 0]  # body x axis projected on the ground
            norm = math.hypot(hx, hy)
            out[k] = (origin[0], origin[1], hy / norm, hx / norm)
        return out.reshape(-1)

    def wheel_targets(self, u: np.ndarray) -> np.ndarray:
        """Clipped ``[v, omega]`` per robot -> wheel angular velocities ``(n, 2)`` [left, right] rad/s."""
        u = self.clip(u).reshape(self.n, 2)
        half = u[:, 1] * WHEEL_SEPARATION / 2
        return np.stack([u[:, 0] - half, u[:, 0] + half], axis=1) / WHEEL_RADIUS

    def step(self, u: np.ndarray) -> np.ndarray:
        self._stepped = True
        self._hold(self.wheel_targets(u))
        for _ in range(self.substeps):
            self.pb.stepSimulation()
        return self.observe()

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        """Uniform positions in the start regions and headings in their ranges, rejection-sampled
        jointly so that every pair of robots is at least ``min_separation`` apart."""
        for _ in range(10000):
            pos = np.stack([reg.sample(rng) for reg, _, _ in self.starts])
            d = np.linalg.norm(pos[:, None] - pos[None], axis=-1) + np.eye(self.n) * 1e9
            if d.min() >= self.min_separation:
                th = np.array([rng.uniform(lo, hi) for _, lo, hi in self.starts])
                return np.column_stack([pos, np.sin(th), np.cos(th)]).reshape(-1)
        raise DescriptorError(self.robot.path, "init.min_separation", f"cannot place {self.n} robots "
                              f"{self.min_separation} m apart in their start regions (init.robots) in 10000 tries")

    def render(self, path: Path, regions: list[Any] | None = None, width: int = 960,
               height: int = 720) -> Path:
        """Top-down PNG of the arena, ``regions`` (default: the scene's) and the robots."""
        regs = list(self.regions.values()) if regions is None else list(regions)
        regs = [r for r in regs if not self._is_arena(r)]  # the arena is drawn as a frame
        pts = [np.asarray(self.observe()).reshape(self.n, 4)[:, :2]]
        if self.arena is not None:
            pts.append(np.array([self.arena.lo, self.arena.hi]))
        for r in regs:
            pts.append(np.array([r.lo[:2], r.hi[:2]]) if r.kind == "box"
                       else np.asarray(r.center[:2]) + np.array([[-r.radius] * 2, [r.radius] * 2]))
        allp = np.concatenate(pts)
        pad = 0.3 + 0.03 * np.ptp(allp, axis=0).max()
        extent = (*(allp.min(axis=0) - pad), *(allp.max(axis=0) + pad))
        return render_topdown(self.pb, path, self.arena, regs, extent, width, height)

    def _is_arena(self, r: Any) -> bool:
        a = self.arena
        return (a is not None and r.kind == "box" and np.allclose(r.lo[:2], a.lo)
                and np.allclose(r.hi[:2], a.hi))

    def close(self) -> None:
        if getattr(self, "pb", None) is not None:
            self.pb.disconnect()
            self.pb = None


def _robot_index(params: dict[str, Any], robot: Any) -> int:
    if not isinstance(robot, int) or isinstance(robot, bool) or robot < 1:
        raise ValueError(f"robot must be a robot number 1, 2, ..., got {robot!r}")
    n = params.get("n_robots")
    if isinstance(n, int) and robot > n:
        raise ValueError(f"robot {robot} does not exist (params.n_robots = {n})")
    return robot - 1


@register_signal_map("fleet_heading", doc="heading theta = atan2(sin, cos) of robot `robot` (1-based), rad")
def heading_map(ctx: Any, robot: int = 1) -> tuple[int, SignalFn]:
    k = _robot_index(ctx.params, robot)

    def fn(states: torch.Tensor) -> torch.Tensor:
        return torch.atan2(states[..., 4 * k + 2], states[..., 4 * k + 3]).unsqueeze(-1)

    return 1, fn


@register_signal_map("fleet_direction", doc="unit heading vector [cos, sin] of robot `robot` (1-based)")
def direction_map(ctx: Any, robot: int = 1) -> tuple[int, SignalFn]:
    k = _robot_index(ctx.params, robot)
    index = torch.tensor([4 * k + 3, 4 * k + 2])

    def fn(states: torch.Tensor) -> torch.Tensor:
        return states.index_select(-1, index.to(states.device))

    return 2, fn
