"""What scripts rely on: exit codes, strict JSON documents, and a monitor that starts fast.

Exit codes of every ``stlctl`` command::

    0  ok
    1  bad input (a spec, descriptor, trace, run directory or option value; one message on stderr)
    2  usage (unknown option, missing argument: the command line's own message)
    3  violation: ``monitor --fail-on-violation`` and some trace does not satisfy the spec
    70 a bug in stlctl (a traceback and where to report it)
    130 interrupted (Ctrl-C)

JSON output (``--json``) is strict: non-finite numbers are ``null`` (:mod:`stlctl.api.jsonout`).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

EXIT_OK, EXIT_INPUT, EXIT_USAGE, EXIT_VIOLATION = 0, 1, 2, 3


@dataclass(frozen=True)
class TraceResult:
    """One monitored trace: as :class:`stlctl.monitor.MonitorResult`."""

    path: Path
    samples: int
    robustness: float
    satisfied: bool


def fast_monitor(spec_path: Path, paths: list[Path], dt: float | None = None,
                 strict_until: bool = False) -> list[TraceResult] | None:
    """Classical robustness of CSV traces without a robot, in numpy (no torch import).

    The same results as :func:`stlctl.monitor.monitor_traces` for ``semantics="classical"`` and no
    robot; ``satisfied`` is the exact verdict (a non-strict comparison holds at robustness 0). None
    when this stlctl's trace reader has no numpy path (then use ``monitor_traces``).
    """
    from stlctl import traces as tr_mod

    signal_arrays = getattr(tr_mod, "signal_arrays", None)
    if signal_arrays is None:
        return None
    from stlctl.api import fastmon
    from stlctl.spec import SpecError, parse_spec
    from stlctl.traces import TraceError, read_trace, signal_dims_of

    try:
        text = Path(spec_path).read_text()
    except OSError as exc:
        raise SpecError(f"cannot read {spec_path}: {exc}") from None
    cache: dict[tuple, Any] = {}
    out = []
    for path in paths:
        tr = read_trace(path)
        step = dt if dt is not None else tr.time_step()
        dims = signal_dims_of(tr)
        key = (tuple(sorted(dims.items())), step)
        if key not in cache:
            cache[key] = parse_spec(text, str(spec_path), dims, step, for_filter=False)
        spec = cache[key]
        if tr.length < spec.horizon + 1:
            raise TraceError(f"{tr.path}: {tr.length} samples, but the formula needs {spec.horizon + 1} "
                             f"(horizon {spec.horizon} steps)")
        sig = signal_arrays(tr, {n: dims[n] for n in spec.signals})
        rho = fastmon.robustness(spec.formula, sig, strict_until)
        out.append(TraceResult(tr.path, tr.length, rho, _verdict(spec.formula, sig, rho, strict_until)))
    return out


def _verdict(formula: Any, sig: dict[str, Any], rho: float, strict_until: bool) -> bool:
    if rho != 0.0:
        return rho > 0.0
    import torch  # only for a trace that touches a threshold exactly

    from stlctl.api._verdict import verdict

    t = {k: torch.as_tensor(v, dtype=torch.float64).reshape(1, v.shape[0], -1) for k, v in sig.items()}
    return bool(verdict(formula, t, torch.zeros(1, dtype=torch.float64), strict_until)[0])
