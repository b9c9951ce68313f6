"""A sweep's plan: every (spec, grid point, seed) as one ordinary run directory under one folder.

``stlctl sweep SPEC... --robot R --seeds 0-9 --grid improve.lr=1e-3,5e-3 --out DIR`` is the product
of its specs, grid points and seeds; each :class:`Trial` is a run directory ``DIR/<spec>__<grid
point>__s<seed>`` made exactly as ``stlctl train`` makes one (same settings mechanism, same run
format), so every run command (``report``, ``eval``, ``export``, ``train --resume``) works on it.
``DIR/sweep.json`` (the manifest) records the robot, the shared ``--set`` overrides and each
trial's spec, grid point, seed and last status, for the aggregation (:mod:`stlctl.loop.sweep_report`)
and for re-runs: a trial whose run directory has every planned step done is skipped, one with a
run directory but steps left is resumed from its own ``state.json``.
"""

from __future__ import annotations

import itertools
import json
import re
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import yaml

from stlctl.atomic import atomic_write_text
from stlctl.errors import UserError
from stlctl.runlock import safe_name

MANIFEST = "sweep.json"
MAX_SEEDS = 100_000


class SweepError(UserError):
    """A sweep's options or its folder are unusable (bad --seeds/--grid, a folder of another sweep)."""


@dataclass(frozen=True)
class Trial:
    """One run of a sweep: ``grid`` holds the grid's ``key: value`` pairs of this point."""

    name: str
    spec: str
    seed: int
    grid: dict[str, Any] = field(default_factory=dict)

    def point(self) -> str:
        """The grid point as ``key=value,...`` (``-`` without a grid): the aggregation's group key."""
        return point_text(self.grid)

    def overrides(self, base: dict[str, Any]) -> dict[str, Any]:
        """``base`` (the shared --set overrides) with this point's values and its seed, nested by dots."""
        out = json.loads(json.dumps(base))
        for key, value in [*self.grid.items(), ("seed", self.seed)]:
            d = out
            *parents, last = key.split(".")
            for p in parents:
                d = d.setdefault(p, {})
            d[last] = value
        return out


def _text(v: Any) -> str:
    return yaml.safe_dump(v, default_flow_style=True, width=10**6).strip().removesuffix("...").strip()


def point_text(grid: dict[str, Any]) -> str:
    """``key=value,...`` with each value as YAML writes it (as typed: ``true``, ``[16]``), ``-`` for none."""
    return ",".join(f"{k}={_text(v)}" for k, v in grid.items()) or "-"


def parse_seeds(text: str) -> list[int]:
    """``"0-9"``, ``"3"``, ``"0,2,5-7"`` -> sorted distinct seeds."""
    seeds: set[int] = set()
    for part in filter(None, (p.strip() for p in text.split(","))):
        m = re.fullmatch(r"(\d+)\s*(?:-\s*(\d+))?", part)
        if m is None or (m.group(2) is not None and int(m.group(2)) < int(m.group(1))):
            raise SweepError(f"--seeds {text!r}: expected seeds like 0-9 or 0,3,5-7, not {part!r}")
        lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
        if hi - lo + 1 > MAX_SEEDS:  # the set would fill the memory before any trial ran
            raise SweepError(f"--seeds {text!r}: {part} is {hi - lo + 1} seeds; at most {MAX_SEEDS} in one sweep")
        seeds.update(range(lo, hi + 1))
    if not seeds:
        raise SweepError(f"--seeds {text!r}: no seeds")
    return sorted(seeds)


def _split_top(text: str) -> list[str]:
    """Split at commas outside brackets: ``[32,32],[64,64]`` -> two values."""
    parts, depth, cur = [], 0, ""
    for ch in text:
        depth += (ch in "[{") - (ch in "]}")
        if ch == "," and depth == 0:
            parts.append(cur)
            cur = ""
        else:
            cur += ch
    return [*parts, cur]


def _number(v: Any) -> Any:
    """YAML 1.1 reads ``1e-3`` (no dot) as a string; a grid value that looks like a number is one."""
    if isinstance(v, str) and re.fullmatch(r"[-+]?(\d+\.?\d*|\.\d+)[eE][-+]?\d+", v.strip()):
        return float(v)
    return v


def parse_grid(items: list[str]) -> dict[str, list[Any]]:
    """``["improve.lr=1e-3,5e-3", "model.hidden=[32,32],[64,64]"]`` -> ``{key: [values]}`` (YAML scalars)."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key or not values.strip():
            raise SweepError(f"--grid {item!r}: expected KEY=V1,V2,..., e.g. --grid improve.lr=1e-3,5e-3")
        if key in grid or key == "seed":
            raise SweepError(f"--grid {item!r}: {key} is given twice (seeds go in --seeds)")
        try:
            grid[key] = [_number(yaml.safe_load(v)) for v in _split_top(values)]
        except yaml.YAMLError as exc:  # its text spans lines (a caret under the value): the problem only
            why = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise SweepError(f"--grid {item!r}: a value is not valid YAML ({why})") from None
        texts = [_text(v) for v in grid[key]]
        twice = next((t for i, t in enumerate(texts) if t in texts[:i]), None)
        if twice is not None:  # else "two trials would share the run directory ... give specs other names"
            raise SweepError(f"--grid {item!r}: the value {twice} is given twice")
    return grid


def plan_trials(specs: list[str], seeds: list[int], grid: dict[str, list[Any]]) -> list[Trial]:
    """Every spec x grid point x seed, named ``<spec>__<k=v_...>__s<seed>`` (unique, path-safe)."""
    keys = list(grid)
    trials, names = [], set()
    for spec in specs:
        stem = safe_name(Path(spec).stem)
        for values in itertools.product(*(grid[k] for k in keys)):
            point = dict(zip(keys, values, strict=True))
            tag = safe_name("_".join(f"{k.split('.')[-1]}={_text(v)}" for k, v in point.items()), "")
            for seed in seeds:
                name = "__".join(p for p in (stem, tag, f"s{seed}") if p)
                if name in names:
                    raise SweepError(f"two trials would share the run directory {name}: give specs with "
                                     "different names (or grid keys whose last parts differ)")
                names.add(name)
                trials.append(Trial(name, spec, seed, point))
    return trials


def trial_state(run_dir: Path) -> str:
    """``"new"`` (no run directory yet), ``"done"`` (every planned step done) or ``"partial"``."""
    state, config = run_dir / "state.json", run_dir / "config.yaml"
    if not state.is_file() or not config.is_file():
        return "new"
    from stlctl.loop.plan import plan

    try:
        done = set(json.loads(state.read_text())["done"])
        cycles = int((yaml.safe_load(config.read_text()) or {})["train"]["cycles"])
    except (OSError, ValueError, KeyError, TypeError, yaml.YAMLError):
        return "partial"  # let the trial's own resume say what is wrong
    return "done" if all(s.name in done for s in plan(cycles)) else "partial"


def read_manifest(out: Path) -> dict[str, Any] | None:
    path = Path(out) / MANIFEST
    if not path.is_file():
        return None
    try:
        doc = json.loads(path.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise SweepError(f"{path} is unreadable: {exc}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("trials"), dict):
        raise SweepError(f"{path}: not a stlctl sweep manifest (no 'trials' object)")
    for name, t in doc["trials"].items():  # a hand-edited or damaged entry: named, not an AttributeError
        ok = isinstance(t, dict) and isinstance(t.get("grid", {}), dict) and isinstance(t.get("spec"), str) \
            and type(t.get("seed")) is int
        if not ok:
            raise SweepError(f"{path}: trial {name!r} is not a trial entry (an object with spec, seed and grid)")
    return doc


def _same_text(a: Path, b: str | Path) -> bool:
    try:
        return Path(a).read_bytes() == Path(b).read_bytes()
    except OSError:
        return False


def open_manifest(out: Path, robot: str, base: dict[str, Any], trials: list[Trial]) -> dict[str, Any]:
    """The manifest of ``out`` with ``trials`` added; a folder holding a sweep with another robot or
    other shared settings is refused (its runs would not be comparable)."""
    fresh = {"robot": robot, "settings": base, "trials": {}}
    doc = read_manifest(out) or fresh
    runs = [out / name for name in doc["trials"] if (out / name / "robot.yaml").is_file()]
    if doc.get("robot") != robot and runs and all(_same_text(r / "robot.yaml", robot) for r in runs):
        doc["robot"] = robot  # the same descriptor at another path (a new installation): the same sweep
    if doc.get("robot") != robot or doc.get("settings") != base:
        if not any((out / name).exists() for name in doc["trials"]):
            doc = fresh  # no trial of it ever started (Ray missing or unreachable, Ctrl-C): nothing to compare
        else:
            raise SweepError(f"{out} holds a sweep with --robot {doc.get('robot')} and settings "
                             f"{json.dumps(doc.get('settings'))}; this one has --robot {robot} and "
                             f"{json.dumps(base)}: use another --out")
    for t in trials:
        entry = doc["trials"].setdefault(t.name, {})
        plan = json.loads(json.dumps({k: v for k, v in asdict(t).items() if k != "name"}))
        was = {k: entry[k] for k in ("spec", "grid") if k in entry}
        moved = "spec" in was and was["spec"] != t.spec and _same_text(out / t.name / "spec.stl", t.spec)
        if moved:  # the same spec at another path (a new installation, a copy): the same trial
            was["spec"] = t.spec
        if was and was != {k: plan[k] for k in was} and (out / t.name).exists():
            # the name keeps only each grid key's last part and the spec's stem: improve.lr=0.01 and
            # model.lr=0.01, or two specs called reach.stl, share it; skipping it as done would
            # report one setting's run under the other's
            raise SweepError(f"{out / t.name} was trained with spec {was.get('spec')} and grid point "
                             f"{json.dumps(was.get('grid'))}; this sweep plans it with spec {t.spec} and "
                             f"grid point {json.dumps(plan['grid'])}: use another --out")
        entry.update(plan)
        entry.setdefault("status", "pending")
    return doc


def save_manifest(out: Path, doc: dict[str, Any]) -> None:
    Path(out).mkdir(parents=True, exist_ok=True)
    atomic_write_text(Path(out) / MANIFEST, json.dumps(doc, indent=2, default=str))
