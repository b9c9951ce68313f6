"""The keys of a ``system: urdf`` descriptor, checked at load, and the arm's signal maps.

Top-level keys (besides the common ones of :mod:`stlctl.robots.descriptor`)::

    urdf: pybullet_data:kuka_iiwa/model.urdf   # required; see resolve_urdf
    joints: [lbr_iiwa_joint_1, ...]            # controlled joints in state order (default: all movable)
    control: torque                            # torque (added to gravity compensation) | velocity
    joint_damping: 0.5                         # N*m*s/rad on every controlled joint (default: the URDF's)
    base: {position: [0, 0, 0], rpy: [0, 0, 0]}

``params`` may hold ``gravity`` (m/s^2, default 9.81), ``total_torque`` (``none`` | ``clip_to_effort``,
see :mod:`stlctl.robots.urdf_arm`) and ``hold`` (``{joint: value}`` for movable joints that are
not controlled, default 0 clamped into the limits: Panda's fingers).

Signal maps (world frame): ``link_position`` ``{link, offset: [x, y, z]}`` -> (..., 3), a point
fixed on a link; ``link_tilt`` ``{link, axis: [x, y, z]}`` -> (..., 1), the angle in radians
between a link-frame axis and straight down.
"""

from __future__ import annotations

import json
import re
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from stlctl.robots.arm_scene import check_scene
from stlctl.robots.descriptor_io import first_unknown
from stlctl.robots.signals import MapContext
from stlctl.robots.system import SignalFn, SignalMap
from stlctl.robots.urdf import Kinematics, UrdfError, UrdfModel, parse_urdf, tilt_from_down

URDF_KEYS = ("urdf", "joints", "control", "joint_damping", "base")
PARAM_KEYS = ("gravity", "total_torque", "hold")
PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _error(path: Path, key: str, msg: str) -> Exception:
    from stlctl.robots.descriptor import DescriptorError  # here: descriptor imports the systems

    return DescriptorError(path, key, msg)


def resolve_urdf(value: Any, descriptor: Path) -> Path:
    """``pybullet_data:REL`` (shipped with pybullet), ``stlctl:REL`` (shipped with stlctl, relative to
    the package directory), an absolute path, or a path relative to the descriptor's directory."""
    if not isinstance(value, str) or not value.strip():
        raise _error(descriptor, "urdf", f"expected a path to a .urdf file, got {value!r}")
    value = value.strip()
    # `pybullet_data: x.urdf` and `pybullet_data:/x.urdf` mean the same file (a leading / made it absolute)
    rel = value.split(":", 1)[1].strip().lstrip("/") if value.startswith(("pybullet_data:", "stlctl:")) else ""
    if value.startswith("pybullet_data:"):
        import pybullet_data

        path = Path(pybullet_data.getDataPath()) / rel
    elif value.startswith("stlctl:"):
        path = PACKAGE_DIR / rel
    else:
        path = Path(value).expanduser()  # ~/arm.urdf, as the shell would read it
        path = path if path.is_absolute() else Path(descriptor).resolve().parent / path
    if not path.is_file():
        raise _error(descriptor, "urdf", f"no such URDF file: {path}")
    return path


def portable_descriptor_text(descriptor: Path) -> str:
    """The descriptor's text for a copy kept elsewhere (a run directory, as ``robot.yaml``): a ``urdf:``
    path relative to the descriptor becomes absolute, so resuming or evaluating the run finds the same
    file, and a descriptor without ``name:`` gets its file's name (the copy would be named "robot").

    Only the value on the top-level ``urdf:`` line changes and the name is one line on top (comments
    and layout stay); any other descriptor comes back unchanged."""
    return _named(_urdf_absolute(Path(descriptor)), Path(descriptor).stem)


def _named(text: str, name: str) -> str:
    try:
        raw = yaml.safe_load(text)
        if not isinstance(raw, dict) or "name" in raw:
            return text
        named = f"name: {json.dumps(name)}  # the original descriptor's file name\n" + text
        return named if yaml.safe_load(named) == {"name": name, **raw} else text  # "---", "%YAML": unchanged
    except yaml.YAMLError:
        return text


def _urdf_absolute(descriptor: Path) -> str:
    text = descriptor.read_text()
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError:
        return text
    value = raw.get("urdf") if isinstance(raw, dict) else None
    value = value.strip() if isinstance(value, str) else None
    if (raw is None or value is None or raw.get("system") != "urdf"
            or value.startswith(("pybullet_data:", "stlctl:")) or Path(value).expanduser().is_absolute()):
        return text
    absolute = str(Path(descriptor).resolve().parent / value)
    line = re.compile(r"^urdf:[ \t]*(?:'[^']*'|\"[^\"]*\"|[^#\n]*?)[ \t]*(#.*)?$", re.MULTILINE)
    new, count = line.subn(lambda m: f"urdf: {json.dumps(absolute)}" + (f"  {m.group(1)}" if m.group(1) else ""),
                           text, count=1)
    try:  # the value on the next line, a block scalar, an anchor used elsewhere: the edit breaks the YAML
        edited = yaml.safe_load(new) if count == 1 else None
    except yaml.YAMLError:
        edited = None
    if isinstance(edited, dict) and edited.get("urdf") == absolute:
        return new
    return yaml.safe_dump({**raw, "urdf": absolute}, sort_keys=False)  # flow style etc.: drop comments


def _vector(path: Path, key: str, value: Any, n: int = 3) -> list[float]:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise _error(path, key, f"expected a list of {n} numbers, got {value!r}")
    return [float(v) for v in value]


def validate_extra(ctx: MapContext) -> dict[str, Any]:
    """The URDF keys checked and normalised; adds the parsed model and its :class:`Kinematics`."""
    path, raw = ctx.path, ctx.extra
    if "urdf" not in raw:
        raise _error(path, "urdf", "missing required key for system urdf")
    urdf = resolve_urdf(raw["urdf"], path)
    try:
        model = parse_urdf(urdf)
    except UrdfError as exc:
        raise _error(path, "urdf", str(exc)) from None
    movable = model.movable_joints()
    if not movable:
        raise _error(path, "urdf", f"{urdf.name} has no movable joint (revolute, continuous or prismatic)")
    joints = raw.get("joints", list(movable))
    if not isinstance(joints, list) or not joints or not all(isinstance(j, str) for j in joints):
        raise _error(path, "joints", "expected a non-empty list of joint names")
    names = [j.name for j in model.joints]
    for i, name in enumerate(joints):
        if name not in names:
            raise _error(path, f"joints[{i}]", f"unknown joint {name!r} in {urdf.name} (movable: {', '.join(movable)})")
        if name not in movable:
            raise _error(path, f"joints[{i}]", f"joint {name!r} is {model.joint(name).kind}, not movable "
                         f"(movable: {', '.join(movable)})")
        if name in joints[:i]:
            raise _error(path, f"joints[{i}]", f"joint {name!r} listed twice")
    control = raw.get("control", "torque")
    if control not in ("torque", "velocity"):
        raise _error(path, "control", f"expected torque or velocity, got {control!r}")
    damping = raw.get("joint_damping")
    if damping is not None and (not isinstance(damping, (int, float)) or isinstance(damping, bool) or damping < 0):
        raise _error(path, "joint_damping", f"expected a number >= 0 (N*m*s/rad), got {damping!r}")
    base = raw.get("base", {}) or {}
    if not isinstance(base, dict):
        raise _error(path, "base", "expected {position: [x, y, z], rpy: [roll, pitch, yaw]}")
    if (bad := first_unknown(base, ("position", "rpy"))) is not None:  # `positon:` would leave the arm at the origin
        raise _error(path, f"base.{bad}", "unknown key (known: position, rpy)")
    position = _vector(path, "base.position", base.get("position", [0.0, 0.0, 0.0]))
    rpy = _vector(path, "base.rpy", base.get("rpy", [0.0, 0.0, 0.0]))
    if len(ctx.state_names) != 2 * len(joints):
        raise _error(path, "state", f"{len(joints)} joints need {2 * len(joints)} states (angles, then "
                     f"velocities), got {len(ctx.state_names)}" + ("" if "joints" in raw else (
                         f"; without `joints:` every movable joint of {urdf.name} is controlled: {', '.join(joints)}")))
    held = _held(ctx, model, joints)
    return {"urdf": urdf, "model": model, "joints": tuple(joints), "control": control,
            "joint_damping": None if damping is None else float(damping),
            "base": {"position": position, "rpy": rpy}, "held": held,
            "kinematics": Kinematics(model, joints, held, position, rpy)}


def _held(ctx: MapContext, model: UrdfModel, joints: list[str]) -> dict[str, float]:
    unknown = sorted(set(ctx.params) - set(PARAM_KEYS), key=str)
    if unknown:
        raise _error(ctx.path, f"params.{unknown[0]}",
                     f"unknown parameter for system urdf (known: {', '.join(PARAM_KEYS)})")
    if ctx.params.get("total_torque", "none") not in ("none", "clip_to_effort"):
        raise _error(ctx.path, "params.total_torque", "expected none or clip_to_effort, got "
                     f"{ctx.params['total_torque']!r}")
    gravity = ctx.params.get("gravity", 9.81)
    if not isinstance(gravity, (int, float)) or isinstance(gravity, bool):
        raise _error(ctx.path, "params.gravity", f"expected a number (m/s^2), got {gravity!r}")
    hold = ctx.params.get("hold", {}) or {}
    if not isinstance(hold, dict):
        raise _error(ctx.path, "params.hold", "expected a mapping joint -> value")
    movable = model.movable_joints()
    for name, value in hold.items():
        if name not in movable or name in joints:
            raise _error(ctx.path, f"params.hold.{name}", "not a movable joint outside `joints`")
        if not isinstance(value, (int, float)) or isinstance(value, bool):
            raise _error(ctx.path, f"params.hold.{name}", f"expected a number, got {value!r}")
        j = model.joint(name)
        if not j.lower <= value <= j.upper:
            raise _error(ctx.path, f"params.hold.{name}", f"{value} is outside the joint's limits "
                         f"[{j.lower}, {j.upper}]")
    # the default 0 clamped into the limits, as the torch kinematics and the simulated arm both hold it
    return {name: min(max(float(hold.get(name, 0.0)), model.joint(name).lower), model.joint(name).upper)
            for name in movable if name not in joints}


def _arg_vector(key: str, value: Any) -> np.ndarray:
    """A map argument of 3 numbers; a ValueError, which parse_signals reports on the signal's key."""
    if (not isinstance(value, (list, tuple)) or len(value) != 3
            or not all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in value)):
        raise ValueError(f"{key}: expected a list of 3 numbers, got {value!r}")
    return np.asarray(value, dtype=np.float64)


def _link(kin: Kinematics, link: Any) -> str:
    if link is None:
        raise ValueError(f"missing `link` (which link the signal is on; links: {', '.join(kin.model.links)})")
    if not isinstance(link, str) or link not in kin.model.links:
        raise ValueError(f"unknown link {link!r} (links: {', '.join(kin.model.links)})")
    return link


def link_position(ctx: MapContext, link: Any = None, offset: Any = (0.0, 0.0, 0.0)) -> tuple[int, SignalFn]:
    """World position of a point fixed on ``link`` (``offset`` in the link frame), metres: (..., 3)."""
    kin: Kinematics = ctx.extra["kinematics"]
    name, off = _link(kin, link), _arg_vector("offset", offset)

    def fn(x: torch.Tensor) -> torch.Tensor:
        pos, rot = kin.link_pose(x, name)
        return pos + rot @ torch.as_tensor(off, dtype=x.dtype, device=x.device)

    return 3, fn


def link_tilt(ctx: MapContext, link: Any = None, axis: Any = (0.0, 0.0, 1.0)) -> tuple[int, SignalFn]:
    """Angle (rad) between ``axis`` of ``link`` (link frame) and straight down (0, 0, -1): (..., 1)."""
    kin: Kinematics = ctx.extra["kinematics"]
    name, ax = _link(kin, link), _arg_vector("axis", axis)
    if np.linalg.norm(ax) < 1e-12:
        raise ValueError("axis must not be zero")
    ax = ax / np.linalg.norm(ax)
    col = int(np.argmax(np.abs(ax))) if np.count_nonzero(ax) == 1 else -1  # a link axis itself: its column

    def fn(x: torch.Tensor) -> torch.Tensor:
        rot = kin.link_pose(x, name)[1]
        if col >= 0:
            v = rot[..., :, col]  # the strided view, unscaled: rounds exactly like the removed Baxter FK
            return tilt_from_down(v if ax[col] > 0 else -v)
        return tilt_from_down(rot @ torch.as_tensor(ax, dtype=x.dtype, device=x.device))

    return 1, fn


SIGNAL_MAPS = {"link_position": SignalMap("link_position", link_position, link_position.__doc__ or ""),
               "link_tilt": SignalMap("link_tilt", link_tilt, link_tilt.__doc__ or "")}


def check_descriptor(robot: Any) -> None:
    """Counts of states and controls against the joints, the init box against the joint limits."""
    ex, path = robot.extra, robot.path
    n = len(ex["joints"])
    if robot.n_control != n:
        raise _error(path, "controls", f"{n} joints need {n} controls, got {robot.n_control}")
    model = ex["model"]
    for i, name in enumerate(ex["joints"]):
        j = model.joint(name)
        for key in ("low", "high"):
            if key in robot.init and not j.lower <= robot.init[key][i] <= j.upper:
                raise _error(path, f"init.{key}[{i}]", f"{robot.init[key][i]} is outside the limits of "
                             f"{name} [{j.lower}, {j.upper}]")
    if not {"low", "high"} <= set(robot.init):
        raise _error(path, "init", "expected {low: [...], high: [...]}")
    if (bad := first_unknown(robot.init, ("low", "high"))) is not None:  # sampled on low/high: another key is ignored
        raise _error(path, f"init.{bad}",
                     "unknown key for system urdf (known: low, high)")
    if robot.sincos_pairs:  # the model would put two joint angles (or rates) on the unit circle
        raise _error(path, "structure.sincos", "an arm's state is joint positions and velocities, "
                     "never (sin, cos) pairs; leave `structure` out")
    check_scene(robot.scene, lambda key, msg: _error(path, key, msg))
