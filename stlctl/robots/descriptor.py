"""Robot descriptors: ``robots/*.yaml`` -> a validated :class:`RobotSpec`.

A descriptor names a registered simulated system and says everything the rest of stlctl needs
about it: the control period, state and control names, the control box, the initial-state
distribution, and the *signals* a spec may mention (state slices or registered output maps).
Every problem is reported as ``file: key: what is wrong`` (:class:`DescriptorError`).

Format::

    name: unicycle
    system: fleet                 # a registered System
    dt: "1/3"                     # seconds per control step (a number or a fraction)
    substeps: 40                  # physics steps per control step
    state: [px, py, s, c]
    controls:                     # ordered: name -> box
      v:     {low: 0.0, high: 0.75}
      omega: {low: -1.5708, high: 1.5708}
    init: {low: [...], high: [...]}      # uniform, or system-specific keys
    signals:
      p:   {state: [px, py]}      # components by state name
      q:   {slice: [0, 7]}        # state indices [start, stop)
      tilt: {map: link_tilt, link: tool}  # a differentiable output map (robots/signals.py)
    structure: {sincos: [[2, 3]]} # (sin, cos) state pairs the learner re-normalises
    scene: {...}                  # system-specific
    params: {...}                 # system-specific
    train: {...}                  # learning defaults for this robot

A system class may extend the format (all optional): ``descriptor_keys`` (its own top-level keys,
e.g. the URDF arm's ``urdf`` and ``joints``; unknown to other systems), ``validate_extra(ctx)``
(checks them before ``init`` and ``signals`` and returns what ends up in ``RobotSpec.extra``),
``descriptor_signal_maps(ctx)`` (maps looked up before the global ones) and
``check_descriptor(robot)`` (last, on the whole :class:`RobotSpec`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
import yaml

from stlctl.resources import find_robot, robot_index
from stlctl.robots.descriptor_io import first_unknown, non_finite, number, read_text, yaml_problem
from stlctl.robots.errors import DescriptorError  # defined there (no import cycles); importable from here
from stlctl.robots.signals import MapContext, SignalDef, parse_signals
from stlctl.robots.system import System, signal_maps, systems

# The packaged descriptors (they ship in the wheel); the repo's ./robots is a link to them.
ROBOTS_DIR = Path(__file__).resolve().parents[1] / "resources" / "robots"
MAX_SUBSTEPS = 10_000  # physics steps per control step: beyond, a run takes hours (1e12 hung the simulator)


@dataclass(frozen=True)
class RobotSpec:
    name: str
    path: Path
    system: str
    dt: float
    substeps: int
    state_names: tuple[str, ...]
    control_names: tuple[str, ...]
    u_low: tuple[float, ...]
    u_high: tuple[float, ...]
    init: dict[str, Any]
    signals: dict[str, SignalDef]
    sincos_pairs: tuple[tuple[int, int], ...] = ()
    scene: dict[str, Any] = field(default_factory=dict)
    params: dict[str, Any] = field(default_factory=dict)
    train: dict[str, Any] = field(default_factory=dict)
    description: str = ""
    extra: dict[str, Any] = field(default_factory=dict)  # the system's own top-level keys, validated

    @property
    def n_state(self) -> int:
        return len(self.state_names)

    @property
    def n_control(self) -> int:
        return len(self.control_names)

    def signal_dims(self) -> dict[str, int]:
        return {name: s.dim for name, s in self.signals.items()}

    def signals_of(self, states: torch.Tensor) -> dict[str, torch.Tensor]:
        """Evaluate every signal on a state batch ``(..., n)``."""
        return {name: s.fn(states) for name, s in self.signals.items()}

    def make_system(self) -> System:
        return systems()[self.system](self)


def list_descriptors(directory: Path | None = None) -> list[Path]:
    """Descriptors in ``directory``; by default the union of ./robots, $STLCTL_ROBOTS and the
    packaged ones, first wins (:mod:`stlctl.resources`)."""
    if directory is None:
        return [p for p, _ in robot_index().values()]
    return sorted([*directory.glob("*.yaml"), *directory.glob("*.yml")])


def resolve_robot_path(name_or_path: str, directory: Path | None = None) -> Path:
    """``baxter`` -> ``baxter.yaml`` from the lookup order of :mod:`stlctl.resources` (or from
    ``directory``); a path is taken as it is."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        if not p.exists():
            raise DescriptorError(p, "", "no such file")
        return p
    cand = (find_robot(name_or_path) if directory is None else next(
        (directory / f"{name_or_path}{s}" for s in (".yaml", ".yml") if (directory / f"{name_or_path}{s}").exists()),
        None))
    if cand is None or not cand.exists():
        known = ", ".join(x.stem for x in list_descriptors(directory)) or "none"
        raise DescriptorError(name_or_path, "", f"unknown robot (known: {known}; or give a path to a .yaml)")
    return cand


def load_robot(name_or_path: str | Path, directory: Path | None = None) -> RobotSpec:
    path = resolve_robot_path(str(name_or_path), directory)
    try:
        text = read_text(path)
        raw = yaml.safe_load(text)
        problem = yaml_problem(yaml.compose(text, Loader=yaml.SafeLoader))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        raise DescriptorError(path, "", f"{where}not valid YAML ({getattr(exc, 'problem', exc)})") from None
    if not isinstance(raw, dict):
        raise DescriptorError(path, "", "expected a mapping at the top level")
    if problem is not None:
        raise DescriptorError(path, *problem)
    bad = non_finite(raw)
    if bad is not None:
        raise DescriptorError(path, bad[0], f"must be a finite number, got {bad[1]}")
    return _Validator(path, raw).robot()


class _Validator:
    KNOWN = {"name", "description", "system", "dt", "substeps", "state", "controls", "init",
             "signals", "structure", "scene", "params", "train"}

    def __init__(self, path: Path, raw: dict[str, Any]) -> None:
        self.path, self.raw = path, raw

    def err(self, key: str, msg: str) -> DescriptorError:
        return DescriptorError(self.path, key, msg)

    def need(self, key: str) -> Any:
        if key not in self.raw:
            raise self.err(key, "missing required key")
        return self.raw[key]

    def robot(self) -> RobotSpec:
        for key in ("name", "description", "structure", "scene", "params", "train"):
            if key in self.raw and self.raw[key] is None:  # `scene:` with nothing under it: no scene
                del self.raw[key]
        system = self.need("system")
        system_cls = _system_class(system, self.path)
        own = set(getattr(system_cls, "descriptor_keys", ()))
        unknown = sorted(set(self.raw) - self.KNOWN - own, key=str)  # key=str: YAML keys may be numbers
        if unknown:
            raise self.err(unknown[0], f"unknown key (known: {', '.join(sorted(self.KNOWN | own))})")
        dt = number(self.path, "dt", self.need("dt"))
        if dt <= 0:
            raise self.err("dt", f"must be > 0, got {dt}")
        substeps = self.raw.get("substeps", 1)
        if not isinstance(substeps, int) or isinstance(substeps, bool) or not 1 <= substeps <= MAX_SUBSTEPS:
            raise self.err("substeps", f"must be an integer from 1 to {MAX_SUBSTEPS}, got {substeps!r}")
        states = self._names("state")
        cnames, low, high = self._controls()
        for key in ("scene", "params", "train"):
            if not isinstance(self.raw.get(key, {}), dict):
                raise self.err(key, "expected a mapping")
        for key in ("name", "description"):  # str() would turn a list into "['a', 'b']" silently
            if key in self.raw and not isinstance(self.raw[key], str):
                raise self.err(key, f"expected a text, got {self.raw[key]!r}")
        if "name" in self.raw and not self.raw["name"].strip():  # tables and run directories need a name
            raise self.err("name", "expected a non-empty text (or leave `name` out: the file's name is used)")
        ctx = MapContext(self.path, states, dict(self.raw.get("params", {}) or {}),
                         {k: self.raw[k] for k in own if k in self.raw})
        validate_extra = getattr(system_cls, "validate_extra", None)
        if validate_extra is not None:  # before init and signals: the state size and maps may follow from them
            ctx = MapContext(ctx.path, states, ctx.params, dict(validate_extra(ctx)))
        init = self._init(len(states))
        sincos = self._structure(len(states))
        class_maps = getattr(system_cls, "descriptor_signal_maps", None)
        signals = parse_signals(self.need("signals"), ctx, signal_maps(), self.err,
                                class_maps(ctx) if class_maps is not None else None)
        robot = RobotSpec(
            name=str(self.raw.get("name", self.path.stem)), path=self.path, system=system, dt=dt,
            substeps=substeps, state_names=states, control_names=cnames, u_low=low, u_high=high,
            init=init, signals=signals, sincos_pairs=sincos, scene=dict(self.raw.get("scene", {})),
            params=dict(self.raw.get("params", {})), train=dict(self.raw.get("train", {})),
            description=str(self.raw.get("description", "")), extra=ctx.extra,
        )
        check = getattr(system_cls, "check_descriptor", None)
        if check is not None:  # system-specific keys (scene, init) are checked at load, not at first use
            check(robot)
        return robot

    def _names(self, key: str) -> tuple[str, ...]:
        names = self.need(key)
        if not isinstance(names, list) or not names or not all(isinstance(n, str) for n in names):
            raise self.err(key, "expected a non-empty list of names")
        dup = {n for n in names if names.count(n) > 1}
        if dup:
            raise self.err(key, f"duplicate name {sorted(dup)[0]!r}")
        return tuple(names)

    def _controls(self) -> tuple[tuple[str, ...], tuple[float, ...], tuple[float, ...]]:
        controls = self.need("controls")
        if not isinstance(controls, dict) or not controls:
            raise self.err("controls", "expected a mapping name -> {low, high}")
        low, high = [], []
        for name, box in controls.items():
            key = f"controls.{name}"
            if not isinstance(box, dict) or "low" not in box or "high" not in box:
                raise self.err(key, "expected {low: number, high: number}")
            if (bad := first_unknown(box, ("low", "high"))) is not None:  # a typo (`hi: 3`) would be ignored silently
                raise self.err(f"{key}.{bad}", "unknown key (known: low, high)")
            lo = number(self.path, f"{key}.low", box["low"])
            hi = number(self.path, f"{key}.high", box["high"])
            if lo > hi:
                raise self.err(key, f"low > high ({lo} > {hi})")
            if not np.isfinite(hi - lo):  # the box's half-width and centre scale every control: they overflowed to inf
                raise self.err(key, f"the box [{lo}, {hi}] is too wide: high - low overflows")
            low.append(lo)
            high.append(hi)
        return tuple(controls), tuple(low), tuple(high)

    def _init(self, n: int) -> dict[str, Any]:
        init = self.need("init")
        if not isinstance(init, dict):
            raise self.err("init", "expected a mapping")
        for key in ("low", "high"):
            if key in init:
                vals = init[key]
                if not isinstance(vals, list) or len(vals) != n:
                    got = len(vals) if isinstance(vals, list) else type(vals).__name__
                    raise self.err(f"init.{key}", f"expected a list of {n} numbers (one per state), "
                                   f"got {got}")
                init[key] = [number(self.path, f"init.{key}[{i}]", v) for i, v in enumerate(vals)]
        if "low" in init and "high" in init:
            for i, (lo, hi) in enumerate(zip(init["low"], init["high"], strict=True)):
                if lo > hi:
                    raise self.err(f"init.low[{i}]", f"low > high ({lo} > {hi})")
        return init

    def _structure(self, n: int) -> tuple[tuple[int, int], ...]:
        st = self.raw.get("structure", {}) or {}
        if isinstance(st, dict) and set(st) - {"sincos"}:
            raise self.err(f"structure.{sorted(set(st) - {'sincos'}, key=str)[0]}", "unknown key (known: sincos)")
        pairs = st.get("sincos", []) if isinstance(st, dict) else None
        if not isinstance(pairs, list):
            raise self.err("structure.sincos", "expected a list of [sin_index, cos_index] pairs")
        out: list[tuple[int, int]] = []
        for i, pair in enumerate(pairs):
            if (not isinstance(pair, list) or len(pair) != 2
                    or not all(isinstance(j, int) and not isinstance(j, bool) and 0 <= j < n for j in pair)):
                raise self.err(f"structure.sincos[{i}]", f"expected [i, j] with state indices in 0..{n - 1}")
            # the model projects each pair onto the unit circle: a state in two places would be overwritten
            used = {j for p in out for j in p}
            taken = sorted({pair[0], pair[1]} & used) or ([pair[0]] if pair[0] == pair[1] else [])
            if taken:
                raise self.err(f"structure.sincos[{i}]", f"state {taken[0]} appears twice (each pair is two "
                               "different states, each state in at most one pair)")
            out.append((pair[0], pair[1]))
        return tuple(out)


def _system_class(name: Any, path: Path) -> type[System]:
    """The class for ``system: name`` (built-in, entry point or ``module:Class``; robots/plugins.py)."""
    from stlctl.robots.plugins import system_class  # here: plugins imports the systems this module does

    return system_class(name, path)


def sample_states(robot: RobotSpec, n: int, seed: int = 0) -> np.ndarray:
    """``n`` initial states from the robot's distribution (uses the system's sampler)."""
    system = robot.make_system()
    try:
        rng = np.random.default_rng(seed)
        return np.stack([system.sample_initial_state(rng) for _ in range(n)])
    finally:
        system.close()
