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
    boundary: bool = False  # robustness exactly 0: the verdict comes from the Boolean semantics


def fast_monitor(spec_path: Path, paths: list[Path], dt: float | None = None,
                 strict_until: bool = False) -> list[TraceResult]:
    """Classical robustness of CSV traces without a robot, in numpy (no torch import).

    The same results and errors as :func:`stlctl.monitor.monitor_traces` for
    ``semantics="classical"`` and no robot (``tests/test_scripting.py`` compares them); only a
    trace whose robustness is exactly 0 imports torch, for the Boolean verdict.
    """
    import numpy as np

    from stlctl.api import fastmon
    from stlctl.traces import TraceError, read_trace, signal_arrays, signal_dims_of, spec_for_trace

    cache: dict[tuple, Any] = {}
    out = []
    for tr in [read_trace(p) for p in paths]:
        step = dt if dt is not None else tr.time_step(strict=False)
        dims = signal_dims_of(tr)
        key = (tuple(sorted(dims.items())), step)
        if key not in cache:
            cache[key] = spec_for_trace(spec_path, tr, step)
        spec = cache[key]
        if tr.length < spec.horizon + 1:
            raise TraceError(f"{tr.path}: {tr.length} samples, but the formula needs {spec.horizon + 1} "
                             f"(horizon {spec.horizon} steps)")
        sig = signal_arrays(tr, {n: dims[n] for n in spec.signals})
        with np.errstate(all="ignore"):  # overflow to inf is a value (null in JSON); NaN is refused below
            rho = fastmon.robustness(spec.formula, sig, strict_until, tr.length)
        if np.isnan(rho):
            raise TraceError(f"{tr.path}: the robustness is undefined (NaN) on this trace: an operation of the "
                             "spec, such as 0/0 or a negative number to a fractional power, has no value here")
        holds = rho > 0 if rho != 0 else _verdict(spec.formula, sig, strict_until, tr.length)
        out.append(TraceResult(tr.path, tr.length, rho, bool(holds), rho == 0))
    return out


def _verdict(formula: Any, sig: dict[str, Any], strict_until: bool, length: int) -> bool:
    import torch  # only for a trace that touches a threshold exactly

    from stlctl.spec.verdict import satisfied

    t = {k: torch.as_tensor(v, dtype=torch.float64).reshape(1, v.shape[0], -1) for k, v in sig.items()}
    if not t:  # a formula that reads no signal (1 >= 1): the engine takes B and T from a stand-in
        t = {"": torch.zeros(1, length, 1, dtype=torch.float64)}
    return bool(satisfied(formula, t, strict_until)[0])


# ---------------------------------------------------------------- --json documents
def check_doc(checked: Any, violations: list[Any], warnings: list[str] | None = None) -> dict[str, Any]:
    """``stlctl check --json``: the checked spec as data; ``warnings``: the robot descriptor's (texts as
    check prints them after ``warning:``, e.g. a urdf arm's joint damping too stiff for its substep)."""
    s, rob = checked.spec, checked.robot
    dims = checked.signal_dims or {}
    return {"spec": s.source.name, "robot": rob.name if rob is not None else None, "horizon": s.horizon,
            "samples_needed": s.horizon + 1, "dt": s.dt, "formula": s.text(),
            "signals": {n: dims.get(n, 1) for n in sorted(s.signals)},
            "barriers": [{"steps": [b.a, b.b], "label": b.label, "class": b.kind,
                          "variables": [f"{n}[{k}]" for n, k in b.variables]} for b in s.barriers],
            "start_violations": [{"part": v.part, "conjunct": v.text, "fraction": v.fraction, "starts": v.starts}
                                 for v in violations],
            "warnings": list(warnings or [])}


def robots_doc(entries: list[Any]) -> list[dict[str, Any]]:
    """``stlctl robots --json``: one object per descriptor found."""
    out = []
    for e in entries:
        r = e.robot
        doc: dict[str, Any] = {"name": e.name, "path": str(e.path), "from": e.origin, "valid": r is not None}
        if r is None:
            doc["error"] = e.error
        else:
            doc.update(system=r.system, dt=r.dt, states=list(r.state_names), controls=list(r.control_names),
                       signals={n: sd.dim for n, sd in r.signals.items()}, description=e.summary)
        out.append(doc)
    return out


def monitor_doc(results: list[Any]) -> list[dict[str, Any]]:
    """``stlctl monitor --json``: per trace its robustness (null if not finite) and verdict."""
    return [{"trace": str(r.path), "samples": r.samples, "robustness": r.robustness, "satisfied": bool(r.satisfied)}
            for r in results]


def report_doc(run_dirs: list[Path]) -> list[dict[str, Any]]:
    """``stlctl report --json``: per run its seed, every cycle's evaluation, the safety of its collected
    system runs (``collection``, as in ``stlctl eval --json``) and the wall time per phase."""
    from stlctl.loop.collection import collection_json, collection_rows
    from stlctl.loop.report import cycle_rows, open_results

    out = []
    for path in run_dirs:
        run = open_results(path)
        secs: dict[str, float] = {}
        for m in run.metrics():
            if m.get("event") == "step":
                secs[m["step"]] = secs.get(m["step"], 0.0) + float(m["seconds"])
        out.append({"run": str(run.path), "seed": (run.config().get("train") or {}).get("seed"),
                    "cycles": [rec.as_dict() for rec in cycle_rows(run)],
                    "collection": collection_json(collection_rows(run)), "wall_seconds": secs})
    return out
