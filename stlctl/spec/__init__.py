"""The ``.stl`` specification language: parse, check, classify.

>>> spec = parse_spec("task = F[0, 5] (x >= 1)")
>>> spec.horizon
5
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

from stlctl.spec.ast import Ball, Box, Formula, horizon, make_and, regions_used, signals_used
from stlctl.spec.errors import (
    HorizonTooLongError,
    SafetyClassError,
    Source,
    SpecError,
    TypeMismatchError,
    normalize_newlines,
)
from stlctl.spec.files import check_dt, read_spec_text
from stlctl.spec.parse import end_pos, parse_text
from stlctl.spec.pretty import formula_text, spec_source
from stlctl.spec.safety import Barrier, classify_safety

if TYPE_CHECKING:
    from stlctl.robots.descriptor import RobotSpec

__all__ = ["Spec", "SpecError", "load_spec", "parse_spec", "read_spec_text", "Barrier"]


@dataclass(frozen=True)
class Spec:
    """A checked specification. The trained formula is ``task and safety``."""

    source: Source
    task: Formula | None
    safety: Formula | None
    formula: Formula
    dt: float | None
    regions: dict[str, Box | Ball] = field(default_factory=dict)
    consts: dict[str, Any] = field(default_factory=dict)
    barriers: tuple[Barrier, ...] = ()

    @property
    def horizon(self) -> int:
        """Steps after t = 0 the formula reads; a run needs ``horizon + 1`` samples."""
        return horizon(self.formula)

    @property
    def name(self) -> str:
        return Path(self.source.name).stem

    @property
    def signals(self) -> set[str]:
        return signals_used(self.formula)

    def all_regions(self) -> dict[str, Box | Ball]:
        return {**self.regions, **regions_used(self.formula)}

    def text(self) -> str:
        return formula_text(self.formula)

    def to_source(self) -> str:
        """Re-parseable source of the checked spec (intervals in steps, constants folded)."""
        return spec_source(self.task, self.safety, self.all_regions())


def parse_spec(text: str, name: str = "<spec>", signals: dict[str, int] | None = None,
               dt: float | None = None, max_steps: int | None = None, for_filter: bool = True,
               signal_origin: str = "the robot's signals") -> Spec:
    """Parse and check spec text; ``signals`` maps the robot's signal names to dimensions.

    ``signal_origin`` says where ``signals`` came from, for the hint of an unknown name (e.g. the
    columns of a CSV file).

    ``for_filter``: also classify ``safety`` into barrier rows for the CBF filter, which restricts
    its conjuncts to ``G[a,b] (affine or quadratic predicate)``. Monitoring passes False: any
    formula may be monitored, the restriction is only for building a filter (``check --robot``, ``train``).
    """
    source = Source(text, name)
    dt = check_dt(dt, name)
    parsed = parse_text(text, name, signals, dt, signal_origin)
    if parsed.task is None and parsed.safety is None:
        # located after the last code (1:1 in an empty file), so the message has file:line:col like any other
        raise TypeMismatchError("the spec defines neither 'task' nor 'safety'", end_pos(normalize_newlines(text)),
                                "add a line like: task = F[0, 10] (p in goal)").with_source(source)
    formula = make_and([f for f in (parsed.task, parsed.safety) if f is not None])
    try:
        barriers = tuple(classify_safety(parsed.safety, formula_text)) if for_filter else ()
    except SafetyClassError as exc:
        note = "only the safety filter (check --robot, train) needs this form; `stlctl monitor` takes any formula"
        exc.hint = f"{exc.hint}; {note}" if exc.hint else note
        raise exc.with_source(source) from None
    spec = Spec(source, parsed.task, parsed.safety, formula, dt, parsed.regions, parsed.consts, barriers)
    if max_steps is not None and spec.horizon > max_steps:
        longest_is_task = parsed.task is not None and horizon(parsed.task) == spec.horizon
        where = parsed.task_pos if longest_is_task else parsed.safety_pos
        raise HorizonTooLongError(f"the formula needs {spec.horizon} steps after t = 0 but a run has only "
                                  f"{max_steps}", where, "shorten the intervals or lengthen the run"
                                  ).with_source(source)
    return spec


def load_spec(path: str | Path, robot: RobotSpec | None = None, dt: float | None = None,
              max_steps: int | None = None, for_filter: bool = True) -> Spec:
    """Read a ``.stl`` file; with a robot, its signals and dt (``dt`` overrides the robot's)."""
    p = Path(path)
    text = read_spec_text(p)
    signals = robot.signal_dims() if robot is not None else None
    if dt is None and robot is not None:
        dt = robot.dt
    return parse_spec(text, str(p), signals, dt, max_steps, for_filter)
