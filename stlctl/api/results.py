"""Evaluation results you can inspect: ``stlctl eval RUN --out DIR`` keeps every episode.

``DIR/episodes.json`` lists, per mode (``cbf``: through the filter, ``no_cbf``: without) and
episode: the initial state, the classical robustness of ``task and safety`` and of ``safety``,
``satisfied`` (robustness > 0 and no emergency stop: the success of the paper's Table I),
``unsafe`` (safety robustness < 0 or an emergency stop), the e-stop step, the filter's
corrections (steps it changed the control, the largest and the summed correction, infeasible
steps) and the episode's CSV. ``DIR/<mode>/episode_NNN.csv`` holds ``t``, every robot signal
(``p.x``, ``p.y``, ... or ``q[0]``, ...) and the states, over the ``horizon + 1`` samples the
evaluation scored (an e-stopped robot is held where it stopped), so that
``stlctl monitor SPEC DIR/cbf/episode_003.csv`` reads it back and gives the same robustness.
"""

from __future__ import annotations

import csv
import io
from pathlib import Path
from typing import Any

import numpy as np

from stlctl.api.jsonout import dumps
from stlctl.errors import UserError

EPISODES = "episodes.json"
ROW_KEYS = {"episode", "robustness", "satisfied", "unsafe", "estop_step", "csv"}  # what report --episodes shows


def _columns(robot: Any, states: np.ndarray) -> tuple[list[str], np.ndarray]:
    """Header and values: t, the signals by component, then the states not already named."""
    import torch

    with torch.no_grad():
        sig = robot.signals_of(torch.as_tensor(states, dtype=torch.float64))
    names, cols = [], []
    for name, v in sig.items():
        v = v.numpy().reshape(len(states), -1)
        if v.shape[1] == 1 and name in ("t", "time"):  # a CSV's t and time columns are its time stamps: a
            continue  # robot's scalar signal t (a clock state) made the header "t,x,t", which monitor refuses
        if v.shape[1] == 1:
            names.append(name)
        else:
            names += [f"{name}.{'xyz'[i]}" if v.shape[1] <= 3 else f"{name}[{i}]" for i in range(v.shape[1])]
        cols.append(v)
    taken = set(names)
    extra = [i for i, s in enumerate(robot.state_names) if s not in taken and s not in ("t", "time")]
    names = ["t", *names, *[robot.state_names[i] for i in extra]]
    t = np.arange(len(states), dtype=np.float64)[:, None] * robot.dt
    return names, np.hstack([t, *cols, states[:, extra]])


def _csv(names: list[str], values: np.ndarray) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(names)
    w.writerows([[repr(float(x)) for x in row] for row in values])
    return buf.getvalue()


def _make_out(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a directory")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, FileNotFoundError, NotADirectoryError, PermissionError) as exc:  # not a full disk
        raise UserError(f"--out {out}: cannot create it ({exc.strerror})") from None


def write_episodes(spec: Any, robot: Any, evaluation: Any, out: Path, cycle: int) -> Path:
    """Write ``evaluation``'s episodes (a :class:`stlctl.loop.evaluate.Evaluation`) under ``out``."""
    from stlctl.atomic import atomic_write_text
    from stlctl.loop.evaluate import robustness_of

    out = Path(out)
    _make_out(out)
    steps = spec.horizon
    doc: dict[str, Any] = {"cycle": cycle, "spec": spec.source.name, "robot": robot.name, "horizon": steps,
                           "modes": {}}
    for mode, eps in evaluation.episodes.items():
        held = np.stack([ep.held(steps) for ep in eps])
        rho, rho_safe = robustness_of(spec, robot, held), robustness_of(spec, robot, held, "safety")
        rows = []
        for i, ep in enumerate(eps):
            rel = f"{mode}/episode_{i:03d}.csv"
            names, values = _columns(robot, held[i])
            atomic_write_text(out / rel, _csv(names, values))
            corr = [float(f.get("correction", 0.0)) for f in ep.filter_infos]
            rows.append({"episode": i, "x0": ep.states[0], "robustness": float(rho[i]),
                         "safety_robustness": float(rho_safe[i]), "satisfied": bool(rho[i] > 0 and not ep.estopped),
                         "unsafe": bool(rho_safe[i] < 0 or ep.estopped), "estop_step": ep.estop_step,
                         "filter_steps": len(ep.filter_infos),
                         "corrected_steps": sum(bool(f.get("modified")) for f in ep.filter_infos),
                         "infeasible_steps": sum(bool(f.get("infeasible")) for f in ep.filter_infos),
                         "max_correction": max(corr, default=0.0), "total_correction": float(sum(corr)),
                         "csv": rel})
        doc["modes"][mode] = rows
    atomic_write_text(out / EPISODES, dumps(doc, indent=2) + "\n")
    return out


def failed_episodes(directory: Path) -> list[dict[str, Any]]:
    """The episodes of an ``eval --out`` directory that did not succeed, each with its mode and CSV path."""
    import json

    path = Path(directory) / EPISODES
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise UserError(f"{path}: no such file (write it with: stlctl eval RUN --out {directory})") from None
    except (OSError, ValueError) as exc:
        raise UserError(f"{path}: cannot read ({exc})") from None
    modes = doc.get("modes") if isinstance(doc, dict) else None
    if not isinstance(modes, dict) or not all(isinstance(rows, list) and all(
            isinstance(r, dict) and r.keys() >= ROW_KEYS for r in rows) for rows in modes.values()):
        raise UserError(f"{path}: not the episodes of stlctl eval --out (write it again with: stlctl eval RUN "
                        f"--out {directory})")
    return [{**row, "mode": mode, "csv": str(Path(directory) / row["csv"])}
            for mode, rows in modes.items() for row in rows if not row.get("satisfied")]


def evaluate_to(ctx: Any, out: Path, cycle: int | None = None, episodes: int | None = None,
                workers: int | None = None) -> Any:
    """``stlctl eval RUN --out DIR``: evaluate a cycle (not recorded as the run's step) and keep every
    episode under ``out``; returns the :class:`~stlctl.loop.evaluate.CycleEval`."""
    import dataclasses

    from stlctl.loop.steps import evaluate_cycle

    if workers is not None:
        ctx = dataclasses.replace(ctx, cfg=dataclasses.replace(ctx.cfg, eval_workers=workers))
    if episodes is not None and episodes < 1:
        from stlctl.settings import SettingsError

        raise SettingsError(f"--episodes must be at least 1, got {episodes}")
    k = ctx.trained_cycle(cycle)
    _make_out(Path(out))  # before the work: a bad --out found after the evaluation wastes it
    rec, res = evaluate_cycle(ctx, k, episodes)
    write_episodes(ctx.spec, ctx.robot, res, out, k)
    return rec
