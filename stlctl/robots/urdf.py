"""URDF kinematics in torch: parse a URDF's joint tree and compute link frames, batched.

The chain is read from the same file PyBullet simulates, so the signals a spec mentions and the
simulated arm cannot drift apart. Every joint contributes its fixed origin ``[R(rpy) | xyz]``
(URDF fixed-axis roll-pitch-yaw, ``R = Rz(yaw) Ry(pitch) Rx(roll)``) followed by its motion about
the ``axis`` in the child frame: a rotation by ``q`` about the normalised axis (revolute,
continuous; Rodrigues' formula) or a translation by ``q * axis`` (prismatic; PyBullet does not
normalise a prismatic axis, so neither does this model); fixed joints only have the origin. A link's frame
in the world is ``T_base * prod(T_origin_i * T_motion_i(q_i))`` over the joints from the root.

:class:`Kinematics` evaluates these products on joint-angle batches ``(..., n)`` (or states
``(..., 2n)``, angles first) with pure torch, so gradients flow from STL robustness back to a
policy; float32 and float64 both work. Joints that are movable but not controlled (Panda's
fingers) enter with the constant value they are held at.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np
import torch

from stlctl.robots.urdf_values import UrdfError, check_inertial, floats, number, read_xml

MOVABLE = ("revolute", "continuous", "prismatic")
SUPPORTED = (*MOVABLE, "fixed")


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF fixed-axis roll-pitch-yaw: ``Rz(yaw) @ Ry(pitch) @ Rx(roll)``."""
    cr, sr, cp, sp, cy, sy = (math.cos(roll), math.sin(roll), math.cos(pitch), math.sin(pitch),
                              math.cos(yaw), math.sin(yaw))
    rx = np.array([[1, 0, 0], [0, cr, -sr], [0, sr, cr]])
    ry = np.array([[cp, 0, sp], [0, 1, 0], [-sp, 0, cp]])
    rz = np.array([[cy, -sy, 0], [sy, cy, 0], [0, 0, 1]])
    return rz @ ry @ rx


@dataclass(frozen=True)
class Joint:
    name: str
    kind: str
    parent: str
    child: str
    rot: np.ndarray      # origin rotation (3, 3): x_parent = rot @ x_child + xyz
    xyz: np.ndarray      # origin translation (3,)
    axis: np.ndarray     # axis in the child frame (3,): unit for rotations, as written for prismatic
    lower: float         # limits (-inf/inf for continuous or unlimited)
    upper: float
    effort: float
    damping: float

    @property
    def movable(self) -> bool:
        return self.kind in MOVABLE


@dataclass(frozen=True)
class UrdfModel:
    path: Path
    root: str
    links: tuple[str, ...]
    joints: tuple[Joint, ...]

    def joint(self, name: str) -> Joint:
        for j in self.joints:
            if j.name == name:
                return j
        raise KeyError(name)

    def movable_joints(self) -> tuple[str, ...]:
        return tuple(j.name for j in self.joints if j.movable)

    def chain_to(self, link: str) -> list[Joint]:
        """Joints from the root to ``link``, root first."""
        by_child = {j.child: j for j in self.joints}
        path: list[Joint] = []
        while link != self.root:
            joint = by_child[link]
            path.append(joint)
            link = joint.parent
        return path[::-1]


def _joint(el: ET.Element) -> Joint:
    name, kind = el.get("name", ""), el.get("type", "?")
    if kind not in SUPPORTED:
        raise UrdfError(f"joint {name!r}: type {kind!r} is not supported (only {', '.join(SUPPORTED)})")
    parent, child, origin = el.find("parent"), el.find("child"), el.find("origin")
    if parent is None or child is None:
        raise UrdfError(f"joint {name!r}: needs <parent link=...> and <child link=...>")
    xyz = floats(origin.get("xyz") if origin is not None else None, "0 0 0", 3, f"joint {name!r} xyz")
    rpy = floats(origin.get("rpy") if origin is not None else None, "0 0 0", 3, f"joint {name!r} rpy")
    ax_el = el.find("axis")
    axis = floats(ax_el.get("xyz") if ax_el is not None else None, "1 0 0", 3, f"joint {name!r} axis")
    norm = float(np.linalg.norm(axis))
    if kind in MOVABLE and norm < 1e-12:
        raise UrdfError(f"joint {name!r}: zero axis")
    lim, dyn = el.find("limit"), el.find("dynamics")
    if kind in ("revolute", "prismatic") and lim is None:  # PyBullet refuses the file without it
        raise UrdfError(f"joint {name!r}: a {kind} joint needs <limit lower=... upper=... effort=... velocity=...>")
    # As PyBullet reads them: a missing lower is 0, a missing upper -1, and lower > upper means no limit.
    lower, upper = number(lim, "lower", 0.0, name), number(lim, "upper", -1.0, name)
    if kind not in ("revolute", "prismatic") or lower > upper:
        lower, upper = -math.inf, math.inf
    return Joint(name, kind, parent.get("link", ""), child.get("link", ""), rpy_matrix(*rpy), xyz,
                 axis if kind == "prismatic" or norm == 0 else axis / norm, lower, upper,
                 number(lim, "effort", math.inf, name), number(dyn, "damping", 0.0, name))


@lru_cache(maxsize=16)
def parse_urdf(path: Path) -> UrdfModel:
    """Read the link tree of ``path``; raises :class:`UrdfError` for files that are not a tree."""
    root_el = read_xml(path)
    for el in root_el.iter():  # <robot xmlns="...">: tinyxml2 knows no namespaces, PyBullet reads the file as if none
        if isinstance(el.tag, str) and el.tag.startswith("{"):
            el.tag = el.tag.split("}", 1)[1]
    if root_el.tag != "robot":  # an SDF or MJCF file: PyBullet's loadURDF refuses it too
        raise UrdfError(f"{path} is not a URDF: its root element is <{root_el.tag}>, not <robot>")
    links = tuple(el.get("name", "") for el in root_el.findall("link"))
    for el in root_el.findall("link"):
        check_inertial(el)
    joints = tuple(_joint(el) for el in root_el.findall("joint"))
    # PyBullet refuses these files only when it loads them (at the first run, "Cannot load URDF file";
    # a joint without a name crashed it)
    for kind, names in (("link", links), ("joint", [j.name for j in joints])):
        if "" in names:
            raise UrdfError(f"{path}: a {kind} without a name=...")
        twice = sorted({n for n in names if names.count(n) > 1})
        if twice:
            raise UrdfError(f"{path}: {kind} {twice[0]!r} is defined twice")
    for j in joints:
        for end in (j.parent, j.child):
            if end not in links:
                raise UrdfError(f"{path}: joint {j.name!r} names link {end!r}, which the file does not define")
    _check_tree(path, links, joints)
    return UrdfModel(Path(path), next(n for n in links if n not in {j.child for j in joints}), links, joints)


def _check_tree(path: Path, links: tuple[str, ...], joints: tuple[Joint, ...]) -> None:
    """One root link, one parent joint per other link, every link reached from the root. A loop apart
    from the root (c -> d -> c) passed a count of roots and children, and PyBullet drops it silently."""
    parents: dict[str, list[str]] = {}
    for j in joints:
        parents.setdefault(j.child, []).append(j.name)
    for link, names in parents.items():
        if len(names) > 1:
            raise UrdfError(f"{path}: link {link!r} is the child of joints {', '.join(map(repr, names))}; "
                            "in a URDF each link has one parent joint")
    roots = [name for name in links if name not in parents]
    if len(roots) != 1:
        raise UrdfError(f"{path}: the links do not form one tree: " + (
            f"{len(roots)} links are no joint's child ({', '.join(roots)})" if roots
            else "every link is some joint's child (the joints form a loop)"))
    reached, todo = {roots[0]}, [roots[0]]
    while todo:
        parent = todo.pop()
        for j in joints:
            if j.parent == parent and j.child not in reached:
                reached.add(j.child)
                todo.append(j.child)
    cut = [name for name in links if name not in reached]
    if cut:
        raise UrdfError(f"{path}: links {', '.join(map(repr, cut))} are not connected to the root link "
                        f"{roots[0]!r} (their joints form a loop)")


@dataclass(frozen=True)
class _Step:
    rot: np.ndarray      # fixed rotation before the motion
    xyz: np.ndarray      # fixed translation before the motion
    kind: str            # "revolute" (also continuous), "prismatic" or "none" (suffix)
    axis: np.ndarray
    index: int           # column of q, or -1 for a held joint
    held: float


class Kinematics:
    """Link frames of a URDF as torch functions of the controlled joints' angles.

    ``joints`` are the controlled joints in state order; other movable joints are held at
    ``held[name]`` (default 0, clamped into the joint's limits). ``base_rot``/``base_xyz`` place the
    URDF's root link in the world.
    """

    def __init__(self, model: UrdfModel, joints: Sequence[str], held: Mapping[str, float] | None = None,
                 base_xyz: Sequence[float] = (0.0, 0.0, 0.0),
                 base_rpy: Sequence[float] = (0.0, 0.0, 0.0)) -> None:
        self.model, self.joints = model, tuple(joints)
        self.held = {name: float(v) for name, v in (held or {}).items()}
        self.base = (rpy_matrix(*base_rpy), np.asarray(base_xyz, dtype=np.float64))
        self._steps: dict[str, tuple[_Step, ...]] = {}
        self._tensors: dict[tuple[str, torch.dtype, str], list[tuple[torch.Tensor, ...]]] = {}

    @property
    def n(self) -> int:
        return len(self.joints)

    def held_value(self, joint: Joint) -> float:
        v = self.held.get(joint.name, 0.0)
        return float(min(max(v, joint.lower), joint.upper))

    def steps(self, link: str) -> tuple[_Step, ...]:
        """The chain to ``link`` with fixed joints folded into the next origin (cached)."""
        if link in self._steps:
            return self._steps[link]
        if link not in self.model.links:
            raise KeyError(link)
        rot, xyz = self.base
        out: list[_Step] = []
        for j in self.model.chain_to(link):
            xyz, rot = xyz + rot @ j.xyz, rot @ j.rot
            if not j.movable:
                continue
            kind = "prismatic" if j.kind == "prismatic" else "revolute"
            index = self.joints.index(j.name) if j.name in self.joints else -1
            out.append(_Step(rot, xyz, kind, j.axis, index, self.held_value(j)))
            rot, xyz = np.eye(3), np.zeros(3)
        out.append(_Step(rot, xyz, "none", np.zeros(3), -1, 0.0))
        self._steps[link] = tuple(out)
        return self._steps[link]

    def link_pose(self, x: torch.Tensor, link: str) -> tuple[torch.Tensor, torch.Tensor]:
        """World position ``(..., 3)`` and rotation ``(..., 3, 3)`` (columns = link axes) of ``link``.

        ``x`` holds joint angles ``(..., n)`` or states ``(..., 2n)`` (angles first).
        """
        if x.shape[-1] not in (self.n, 2 * self.n):
            raise ValueError(f"expected (..., {self.n}) joint values or (..., {2 * self.n}) states, "
                             f"got {tuple(x.shape)}")
        kw = {"dtype": x.dtype, "device": x.device}
        shape = x.shape[:-1]
        rot = torch.eye(3, **kw).expand(*shape, 3, 3)
        pos = torch.zeros(3, **kw).expand(*shape, 3)
        # cos/sin of all angles in one call each: the vectorised kernels round like the removed Baxter FK
        cos, sin = torch.cos(x[..., :self.n]), torch.sin(x[..., :self.n])
        for st, (xyz, r0, axis) in zip(self.steps(link), self._constants(link, x.dtype, x.device), strict=True):
            pos = pos + rot @ xyz
            rot = rot @ r0
            if st.kind == "none":
                continue
            q = x[..., st.index] if st.index >= 0 else torch.full(shape, st.held, **kw)
            if st.kind == "prismatic":
                pos = pos + (rot @ axis) * q[..., None]
            elif abs(st.axis[2]) == 1.0:  # about +-z (most arms): R @ Rz(+-q) column by column
                c, s = ((cos[..., st.index, None], sin[..., st.index, None]) if st.index >= 0
                        else (torch.cos(q)[..., None], torch.sin(q)[..., None]))
                s = s if st.axis[2] > 0 else -s
                cx, cy = rot[..., :, 0], rot[..., :, 1]
                rot = torch.stack((c * cx + s * cy, c * cy - s * cx, rot[..., :, 2]), dim=-1)
            else:
                rot = rot @ _axis_rotation(axis, q)
        return pos, rot

    def _constants(self, link: str, dtype: torch.dtype, device: torch.device) -> list[tuple[torch.Tensor, ...]]:
        """The chain's fixed translations, rotations and axes as tensors, cached per dtype and device."""
        key = (link, dtype, str(device))
        if key not in self._tensors:
            kw = {"dtype": dtype, "device": device}
            self._tensors[key] = [(torch.as_tensor(st.xyz, **kw), torch.as_tensor(st.rot, **kw),
                                   torch.as_tensor(st.axis, **kw)) for st in self.steps(link)]
        return self._tensors[key]


def _axis_rotation(axis: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    """Rodrigues: ``cos q I + sin q [a]x + (1 - cos q) a a^T``, shape ``(..., 3, 3)``."""
    ax, ay, az = axis.unbind()
    zero = torch.zeros((), dtype=axis.dtype, device=axis.device)
    skew = torch.stack((torch.stack((zero, -az, ay)), torch.stack((az, zero, -ax)),
                        torch.stack((-ay, ax, zero))))
    c, s = torch.cos(q)[..., None, None], torch.sin(q)[..., None, None]
    eye = torch.eye(3, dtype=axis.dtype, device=axis.device)
    return c * eye + s * skew + (1.0 - c) * torch.outer(axis, axis)


def tilt_from_down(v: torch.Tensor) -> torch.Tensor:
    """Angle (rad) of unit vectors ``v (..., 3)`` from ``(0, 0, -1)``, shape ``(..., 1)``.

    ``atan2(|v x d|, v . d)`` with ``|v x d| = hypot(v_x, v_y)`` and ``v . d = -v_z`` has finite
    gradients everywhere (``acos`` has infinite slope at 0 and pi) except exactly at ``v = d``.
    """
    return torch.atan2(torch.linalg.vector_norm(v[..., :2], dim=-1), -v[..., 2]).unsqueeze(-1)
