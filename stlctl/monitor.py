"""``stlctl monitor``: robustness of recorded traces against a spec."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from stlctl.robots.descriptor import RobotSpec
from stlctl.spec import Spec, SpecError, load_spec
from stlctl.spec.robustness import HorizonError, compile_formula
from stlctl.traces import TraceError, read_trace, signal_dims_of, trace_signals


@dataclass(frozen=True)
class MonitorResult:
    path: Path
    samples: int
    robustness: float
    satisfied: bool


def monitor_traces(spec_path: Path, paths: list[Path], robot: RobotSpec | None = None, dt: float | None = None,
                   semantics: str = "classical", strict_until: bool = False, nu: float = 5.0,
                   temperature: float = 10.0) -> list[MonitorResult]:
    """Evaluate the spec's formula (``task and safety``) at t = 0 on each trace.

    "Satisfied" is decided by the sign of the robustness, which every semantics here gets right
    except ``lse`` (not sound); ``classical`` is the default for that reason.
    """
    traces = [read_trace(p) for p in paths]
    cache: dict[tuple, tuple[Spec, torch.nn.Module]] = {}
    results = []
    for tr in traces:
        step = dt if dt is not None else (robot.dt if robot is not None else tr.time_step())
        dims = None if robot is not None else signal_dims_of(tr)
        key = (tuple(sorted(dims.items())) if dims else None, step)
        if key not in cache:
            if robot is not None:
                spec = load_spec(spec_path, robot, step, for_filter=False)
            else:
                spec = _load_free(spec_path, dims or {}, step)
            cache[key] = (spec, compile_formula(spec.formula, semantics, nu=nu, temperature=temperature,
                                                strict_until=strict_until))
        spec, rob = cache[key]
        if tr.length < spec.horizon + 1:
            raise HorizonError(f"{tr.path}: {tr.length} samples, but the formula needs {spec.horizon + 1} "
                               f"(horizon {spec.horizon} steps)")
        signals = trace_signals(tr, robot, spec.signals)
        with torch.no_grad():
            value = float(rob(signals)[0])
        results.append(MonitorResult(tr.path, tr.length, value, value > 0))
    return results


def _load_free(spec_path: Path, dims: dict[str, int], dt: float | None) -> Spec:
    """Without a robot the CSV header declares the signals."""
    try:
        text = Path(spec_path).read_text()
    except OSError as exc:
        raise SpecError(f"cannot read {spec_path}: {exc}") from None
    from stlctl.spec import parse_spec

    return parse_spec(text, str(spec_path), dims, dt, for_filter=False)


__all__ = ["MonitorResult", "monitor_traces", "TraceError"]
