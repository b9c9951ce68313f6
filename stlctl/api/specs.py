"""Specs, traces and robots as the command line uses them: check, monitor, list, render.

The functions return data (the checked spec and its formula tree, monitor results, descriptor
summaries, the path of a rendered image); printing is the caller's business. Anything the user
can get wrong raises a :class:`~stlctl.errors.UserError` subclass.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

from stlctl.errors import UserError
from stlctl.resources import find_spec
from stlctl.spec import Spec, load_spec
from stlctl.spec.errors import SafetyClassError

if TYPE_CHECKING:  # the robots and the torch monitor only where used: a robot-free check starts fast
    from stlctl.monitor import MonitorResult
    from stlctl.robots.descriptor import RobotSpec

__all__ = ["CheckedSpec", "RobotSummary", "check_spec", "monitor", "render_scene", "robot_list"]


@dataclass(frozen=True)
class CheckedSpec:
    """A spec checked against an optional robot, with what ``stlctl check`` shows of it."""

    spec: Spec
    robot: RobotSpec | None
    tree: list[tuple[int, str]]  # (depth, label) rows of the formula tree
    dt_text: str | None  # the control period as written (``1/3``), None without one
    filter_note: str | None = None  # without a robot: why `safety` cannot give filter rows (not an error)

    @property
    def signal_dims(self) -> dict[str, int] | None:
        return self.robot.signal_dims() if self.robot is not None else None


def _robot(name: str | Path | None) -> RobotSpec | None:
    if name is None:
        return None
    from stlctl.robots.descriptor import load_robot

    return load_robot(name)


def check_spec(path: Path, robot: str | Path | None = None, dt: float | None = None,
               steps: int | None = None) -> CheckedSpec:
    """Parse and check a spec; with a robot, against its signals, dt and longest run (``run_steps``
    of its training settings, unless ``steps`` is given)."""
    from stlctl.spec.parse import fmt_dt
    from stlctl.spec.pretty import tree_lines

    rob = _robot(robot)
    if steps is None and rob is not None:
        from stlctl.loop.config import resolve

        steps = resolve(rob.train, f"{rob.path}: train").run_steps or None
    # A packaged spec by name. The filter's restriction on `safety` is an error only where a filter is
    # built (with a robot); without one the spec is fine for monitoring and the reason is a note.
    path = find_spec(path) or path
    note = None
    try:
        s = load_spec(path, rob, dt, steps)
    except SafetyClassError as exc:
        if rob is not None:
            raise
        s, note = load_spec(path, rob, dt, steps, for_filter=False), exc.render()
    return CheckedSpec(s, rob, tree_lines(s.formula, s.dt), fmt_dt(s.dt) if s.dt else None, note)


def monitor(spec: Path, traces: list[Path], robot: str | Path | None = None, dt: float | None = None,
            semantics: str = "classical", strict_until: bool = False, nu: float = 5.0,
            temperature: float = 10.0) -> list[MonitorResult]:
    """Robustness of recorded traces (CSV) against a spec (see :func:`stlctl.monitor.monitor_traces`)."""
    from stlctl.monitor import monitor_traces

    return monitor_traces(find_spec(spec) or spec, traces, _robot(robot), dt, semantics, strict_until, nu,
                          temperature)


@dataclass(frozen=True)
class RobotSummary:
    """One line of ``stlctl robots``: a descriptor, or why it does not load."""

    name: str
    path: Path
    robot: RobotSpec | None
    error: str | None = None
    origin: str = ""  # where it was found: ./robots, $STLCTL_ROBOTS or packaged

    @property
    def summary(self) -> str:
        """The description's first sentence."""
        return self.robot.description.split(". ")[0].rstrip(".") if self.robot is not None else ""


def robot_list() -> list[RobotSummary]:
    """Every robot descriptor found, loaded (an invalid one carries its error instead)."""
    from stlctl.resources import robot_index
    from stlctl.robots.descriptor import DescriptorError, load_robot

    out = []
    for name, (path, origin) in robot_index().items():  # ./robots, $STLCTL_ROBOTS, packaged: first wins
        try:
            r = load_robot(path)
        except DescriptorError as exc:
            out.append(RobotSummary(name, path, None, str(exc), origin))
            continue
        out.append(RobotSummary(r.name, path, r, None, origin))
    return out


class SceneOutputError(UserError):
    """``robots show``: an image size or an ``--out`` path that cannot be written."""


MAX_PIXELS = 8192  # per side; PyBullet aborts the process (std::bad_alloc) on a negative size


def _check_output(out_path: Path, width: int, height: int) -> None:
    """Before any work: a size PyBullet and the PNG writer can take, and a file path one can write."""
    for opt, v in (("--width", width), ("--height", height)):
        if not 16 <= v <= MAX_PIXELS:
            raise SceneOutputError(f"{opt} must be 16 to {MAX_PIXELS} pixels, got {v}")
    if out_path.is_dir():
        raise SceneOutputError(f"{out_path} is a folder: give the PNG file to write (e.g. {out_path / 'scene.png'})")
    parent = next((p for p in out_path.parents if p.exists()), None)
    if parent is not None and not parent.is_dir():
        raise SceneOutputError(f"cannot write {out_path}: {parent} is a file, not a folder")


def render_scene(name: str | Path, out_path: Path, spec: Path | None = None, width: int = 960,
                 height: int = 720) -> Path:
    """A robot's scene at a sampled initial state, with a spec's regions, as a PNG."""
    import numpy as np

    from stlctl.robots.descriptor import DescriptorError, load_robot

    out_path = Path(out_path)
    _check_output(out_path, width, height)
    rob = load_robot(name)
    # a packaged spec by name, as check and train take it (was: "no such spec file" with the hint to give
    # the very name given)
    regions = list(load_spec(find_spec(spec) or spec, rob).all_regions().values()) if spec else []
    system = rob.make_system()
    try:
        system.reset(system.sample_initial_state(np.random.default_rng(0)))
        try:
            return system.render(out_path, regions, width, height)
        except NotImplementedError as exc:
            # the system's own message names it and says why ("system X cannot render (...)")
            raise DescriptorError(rob.path, "", str(exc) or f"system {rob.system} cannot render") from None
        except OSError as exc:  # a folder one may not write, /proc, a full disk: the file, in one line
            raise SceneOutputError(f"cannot write {out_path}: {exc.strerror or exc}") from None
    finally:
        system.close()
