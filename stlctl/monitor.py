"""``stlctl monitor``: robustness of recorded traces against a spec."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import torch

from stlctl.robots.descriptor import RobotSpec
from stlctl.spec import Spec, load_spec
from stlctl.spec.budget import WindowTooLargeError
from stlctl.spec.robustness import HorizonError, compile_formula
from stlctl.spec.verdict import compile_verdict
from stlctl.traces import TraceError, read_trace, signal_dims_of, spec_for_trace, trace_signals


@dataclass(frozen=True)
class MonitorResult:
    path: Path
    samples: int
    robustness: float
    satisfied: bool
    boundary: bool = False  # robustness exactly 0: the verdict comes from the Boolean semantics


def monitor_traces(spec_path: Path, paths: list[Path], robot: RobotSpec | None = None, dt: float | None = None,
                   semantics: str = "classical", strict_until: bool = False, nu: float = 5.0,
                   temperature: float = 10.0) -> list[MonitorResult]:
    """Evaluate the spec's formula (``task and safety``) at t = 0 on each trace.

    "Satisfied" is the Boolean semantics (``spec.verdict``: non-strict comparisons hold at
    equality), which the sign of the robustness agrees with except at exactly 0 (``boundary``)
    and, for ``lse`` (not sound), near it.
    """
    traces = [read_trace(p) for p in paths]
    cache: dict[tuple, tuple[Spec, torch.nn.Module, torch.nn.Module]] = {}
    results = []
    for tr in traces:
        step = dt if dt is not None else (robot.dt if robot is not None else tr.time_step(strict=False))
        dims = None if robot is not None else signal_dims_of(tr)
        key = (tuple(sorted(dims.items())) if dims else None, step)
        if key not in cache:
            if robot is not None:
                spec = load_spec(spec_path, robot, step, for_filter=False)
            else:
                spec = spec_for_trace(spec_path, tr, step)
            cache[key] = (spec, compile_formula(spec.formula, semantics, nu=nu, temperature=temperature,
                                                strict_until=strict_until), compile_verdict(spec.formula, strict_until))
        spec, rob, boolean = cache[key]
        if tr.length < spec.horizon + 1:
            raise HorizonError(f"{tr.path}: {tr.length} samples, but the formula needs {spec.horizon + 1} "
                               f"(horizon {spec.horizon} steps)")
        signals = trace_signals(tr, robot, spec.signals)
        if not signals:  # a formula that reads no signal (task = true): the engine takes B and T from one
            signals = {"": torch.zeros(1, tr.length, 1, dtype=torch.float64)}
        with torch.no_grad():
            try:
                value = float(rob(signals)[0])
            except WindowTooLargeError as exc:
                raise WindowTooLargeError(f"{spec_path}: {exc} (trace {tr.path}, {tr.length} samples)") from None
            holds = bool(boolean(signals)[0] > 0)
        if math.isnan(value):
            raise TraceError(f"{tr.path}: the robustness is undefined (NaN) on this trace: an operation of the "
                             "spec, such as 0/0 or a negative number to a fractional power, has no value here")
        results.append(MonitorResult(tr.path, tr.length, value, holds, value == 0))
    return results


__all__ = ["MonitorResult", "monitor_traces", "TraceError"]
