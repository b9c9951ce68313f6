"""Differentiable forward kinematics of Baxter's left arm (tool point ``left_gripper``).

The kinematic chain is read from the same URDF that PyBullet simulates
(``assets/baxter_left_arm.urdf``), so the torch model and the simulator cannot drift apart.
Every URDF joint contributes ``T_origin = [R(rpy) | xyz]`` (``R = Rz(yaw) Ry(pitch) Rx(roll)``),
and a revolute joint with angle ``q`` (axis +z of the child frame, as in all of Baxter's joints)
contributes ``Rz(q)`` after it. The tool pose in the arm base frame is::

    T_tool(q) = T_fixed_prefix * prod_i (T_origin_i * Rz(q_i)) * T_fixed_suffix

Signals registered here (all pure torch, batched over leading dimensions, float32 or float64):

* ``baxter_tool_position``: ``(..., 14)`` or ``(..., 7)`` -> ``(..., 3)``, tool point in metres.
* ``baxter_tilt``: ``(..., 14 | 7)`` -> ``(..., 1)``, angle in radians between the gripper axis
  (tool frame +z) and straight down ``(0, 0, -1)``, computed as ``atan2(|z x d|, z . d)``, which
  has finite gradients everywhere (``acos`` has infinite slope at 0 and pi).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stlctl.robots.system import SignalFn, register_signal_map

URDF_PATH = Path(__file__).resolve().parent / "assets" / "baxter_left_arm.urdf"
BASE_LINK = "base"
TOOL_LINK = "left_gripper"
JOINT_NAMES = ("left_s0", "left_s1", "left_e0", "left_e1", "left_w0", "left_w1", "left_w2")


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


Pose = tuple[np.ndarray, np.ndarray]  # (R 3x3, t 3): x_parent = R x_child + t


@dataclass(frozen=True)
class Chain:
    """Base -> tool chain: ``origins[i]`` precedes revolute joint ``i``; ``suffix`` follows the last."""

    origins: tuple[Pose, ...]  # one per revolute joint
    suffix: Pose
    joint_names: tuple[str, ...]


def _compose(a: Pose, b: Pose) -> Pose:
    return a[0] @ b[0], a[1] + a[0] @ b[1]


@lru_cache(maxsize=4)
def load_chain(urdf: Path = URDF_PATH, base: str = BASE_LINK, tool: str = TOOL_LINK) -> Chain:
    """Walk the URDF from ``tool`` up to ``base``; fixed joints are folded into their neighbours."""
    root = ET.parse(urdf).getroot()
    by_child = {j.find("child").get("link"): j for j in root.findall("joint")}
    path = []
    link = tool
    while link != base:
        if link not in by_child:
            raise ValueError(f"{urdf}: no joint leads to link {link!r} from {base!r}")
        joint = by_child[link]
        path.append(joint)
        link = joint.find("parent").get("link")
    path.reverse()
    origins: list[Pose] = []
    names: list[str] = []
    acc = (np.eye(3), np.zeros(3))
    for joint in path:
        o = joint.find("origin")
        xyz = np.array([float(v) for v in (o.get("xyz", "0 0 0") if o is not None else "0 0 0").split()])
        rpy = [float(v) for v in (o.get("rpy", "0 0 0") if o is not None else "0 0 0").split()]
        acc = _compose(acc, (rpy_matrix(*rpy), xyz))
        kind = joint.get("type")
        if kind == "fixed":
            continue
        axis = joint.find("axis")
        if kind != "revolute" or axis is None or [float(v) for v in axis.get("xyz").split()] != [0, 0, 1]:
            raise ValueError(f"{urdf}: joint {joint.get('name')}: only revolute joints about +z are modelled")
        origins.append(acc)
        names.append(joint.get("name"))
        acc = (np.eye(3), np.zeros(3))
    return Chain(tuple(origins), acc, tuple(names))


def tool_pose(x: torch.Tensor, chain: Chain | None = None) -> tuple[torch.Tensor, torch.Tensor]:
    """Tool position ``(..., 3)`` and rotation ``(..., 3, 3)`` (columns = tool axes) in the base frame.

    ``x`` is a state ``(..., 14)`` (angles first) or joint angles ``(..., 7)``.
    """
    chain = chain or load_chain()
    n = len(chain.joint_names)
    if x.shape[-1] not in (n, 2 * n):
        raise ValueError(f"expected (..., {n}) joint angles or (..., {2 * n}) states, got {tuple(x.shape)}")
    q = x[..., :n]
    kw = {"dtype": x.dtype, "device": x.device}
    shape = q.shape[:-1]
    rot = torch.eye(3, **kw).expand(*shape, 3, 3)
    pos = torch.zeros(3, **kw).expand(*shape, 3)
    cos, sin = torch.cos(q), torch.sin(q)
    for i, (r0, t0) in enumerate(chain.origins):
        r0_t, t0_t = torch.as_tensor(r0, **kw), torch.as_tensor(t0, **kw)
        pos = pos + rot @ t0_t
        rot = rot @ r0_t
        c, s = cos[..., i, None], sin[..., i, None]
        # R @ Rz(q): new x = c*x + s*y, new y = -s*x + c*y, z unchanged (columns of R)
        cx, cy, cz = rot[..., :, 0], rot[..., :, 1], rot[..., :, 2]
        rot = torch.stack((c * cx + s * cy, c * cy - s * cx, cz), dim=-1)
    r_s, t_s = chain.suffix
    pos = pos + rot @ torch.as_tensor(t_s, **kw)
    rot = rot @ torch.as_tensor(r_s, **kw)
    return pos, rot


def tool_position(x: torch.Tensor) -> torch.Tensor:
    return tool_pose(x)[0]


def tool_tilt(x: torch.Tensor) -> torch.Tensor:
    """Angle (rad) of the tool z axis from ``(0, 0, -1)``; shape ``(..., 1)``."""
    z = tool_pose(x)[1][..., :, 2]
    # |z x (0,0,-1)| = |(-z_y, z_x, 0)| = hypot(z_x, z_y); z . (0,0,-1) = -z_z
    sin_part = torch.linalg.vector_norm(z[..., :2], dim=-1)
    return torch.atan2(sin_part, -z[..., 2]).unsqueeze(-1)


def _no_args(name: str, args: dict[str, Any]) -> None:
    if args:
        raise TypeError(f"{name} takes no arguments, got {', '.join(sorted(args))}")


@register_signal_map("baxter_tool_position")
def make_tool_position(robot_params: dict[str, Any], **args: Any) -> tuple[int, SignalFn]:
    """Baxter left-arm tool point (frame left_gripper) in the arm base frame, metres: (..., 3)."""
    _no_args("baxter_tool_position", args)
    return 3, tool_position


@register_signal_map("baxter_tilt")
def make_tilt(robot_params: dict[str, Any], **args: Any) -> tuple[int, SignalFn]:
    """Angle (rad) between Baxter's gripper axis and straight down: (..., 1)."""
    _no_args("baxter_tilt", args)
    return 1, tool_tilt
