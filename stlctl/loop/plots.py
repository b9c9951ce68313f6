"""PNG figures of a run: trajectories with the spec's regions, robustness and success per cycle.

Trajectories are drawn for every signal the spec tests against a region (``p in pick``): 2-D
signals in their plane; 3-D signals as two projections (x-y from above, y-z from the side).
"""

from __future__ import annotations

from pathlib import Path
from typing import TYPE_CHECKING, Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import torch  # noqa: E402
from matplotlib.patches import Circle, Rectangle  # noqa: E402

from stlctl.loop.episode import Episode  # noqa: E402
from stlctl.loop.evaluate import CycleEval, robustness_of  # noqa: E402
from stlctl.robots.descriptor import RobotSpec  # noqa: E402
from stlctl.spec import Spec  # noqa: E402
from stlctl.spec.ast import Ball, Box, InRegion, Signal, children  # noqa: E402

if TYPE_CHECKING:
    from stlctl.loop.context import RunContext

COLORS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def region_signals(spec: Spec) -> list[str]:
    """Names of signals the spec places in or out of regions, in order of appearance."""
    names: list[str] = []

    def walk(f: Any) -> None:
        if isinstance(f, InRegion) and isinstance(f.expr, Signal) and f.expr.name not in names:
            names.append(f.expr.name)
        for c in children(f):
            walk(c)

    walk(spec.formula)
    return names


def _draw_region(ax: Any, r: Box | Ball, dims: tuple[int, int], color: str) -> None:
    i, j = dims
    if isinstance(r, Box):
        if max(i, j) >= len(r.lo):
            return
        ax.add_patch(Rectangle((r.lo[i], r.lo[j]), r.hi[i] - r.lo[i], r.hi[j] - r.lo[j], alpha=0.25, color=color))
        ax.text(r.lo[i], r.hi[j], r.name, fontsize=8, va="bottom")
    else:
        if max(i, j) >= len(r.center):
            return
        ax.add_patch(Circle((r.center[i], r.center[j]), r.radius, alpha=0.25, color=color))
        ax.text(r.center[i], r.center[j], r.name, fontsize=8, ha="center", va="center")


def plot_trajectories(spec: Spec, robot: RobotSpec, states: np.ndarray, ok: np.ndarray, path: Path,
                      title: str = "", max_lines: int = 40) -> Path:
    """``states (B, T+1, n)``; ``ok (B,)`` colours satisfied runs green, others red."""
    names = region_signals(spec) or [n for n, s in robot.signals.items() if s.dim in (2, 3)][:1]
    regions = list(spec.all_regions().values())
    with torch.no_grad():
        sig = robot.signals_of(torch.as_tensor(states, dtype=torch.float64))
    dim = max((sig[n].shape[-1] for n in names), default=2)
    views = [(0, 1), (1, 2)] if dim >= 3 else [(0, 1)]
    fig, axes = plt.subplots(1, len(views), figsize=(6 * len(views), 5), squeeze=False)
    labels = "xyz"
    for ax, view in zip(axes[0], views, strict=True):
        for k, r in enumerate(regions):
            _draw_region(ax, r, view, COLORS[k % len(COLORS)])
        for n_i, name in enumerate(names):
            s = sig[name].numpy()
            if s.shape[-1] <= max(view):
                continue
            for b in range(min(len(s), max_lines)):
                ax.plot(s[b, :, view[0]], s[b, :, view[1]], color="tab:green" if ok[b] else "tab:red",
                        alpha=0.5, lw=1, ls=["-", "--", ":"][n_i % 3])
                ax.plot(s[b, 0, view[0]], s[b, 0, view[1]], "k.", ms=3)
        ax.set_xlabel(labels[view[0]])
        ax.set_ylabel(labels[view[1]])
        ax.set_aspect("equal", adjustable="datalim")
        ax.grid(alpha=0.3)
    fig.suptitle(title or f"{spec.name} on {robot.name}: green = satisfied, red = not")
    return _save(fig, path)


def plot_cycles(rows: list[CycleEval], path: Path) -> Path:
    """Success, unsafe and mean robustness per cycle, with and without the filter."""
    fig, axes = plt.subplots(1, 3, figsize=(14, 4))
    cycles = [r.cycle for r in rows]
    for mode, style in (("cbf", "-o"), ("no_cbf", "--s")):
        if not all(mode in r.modes for r in rows):
            continue
        axes[0].plot(cycles, [100 * r.modes[mode].success_rate for r in rows], style, label=mode)
        axes[1].plot(cycles, [100 * r.modes[mode].unsafe_rate for r in rows], style, label=mode)
        axes[2].plot(cycles, [r.modes[mode].mean_robustness for r in rows], style, label=mode)
    if all(r.predicted_success is not None for r in rows):
        axes[0].plot(cycles, [100 * (r.predicted_success or 0.0) for r in rows], ":^", label="predicted (model)")
    for ax, t in zip(axes, ("success [%]", "unsafe [%]", "mean robustness"), strict=True):
        ax.set_title(t)
        ax.set_xlabel("cycle")
        ax.set_xticks(cycles)
        ax.grid(alpha=0.3)
        ax.legend()
    axes[2].axhline(0, color="k", lw=0.5)
    return _save(fig, path)


def plot_corrections(infos: list[list[dict[str, Any]]], path: Path) -> Path:
    """Size of the filter's correction ``|u_safe - u_nom|`` over time, one line per run."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for run in infos[:40]:
        ax.plot([i.get("correction", 0.0) for i in run], alpha=0.5)
    ax.set_xlabel("step")
    ax.set_ylabel("|u_safe - u_nom|")
    ax.set_title("CBF corrections")
    ax.grid(alpha=0.3)
    return _save(fig, path)


def plot_cycle(ctx: RunContext, k: int, episodes: dict[str, list[Episode]]) -> None:
    """The loop's figures after cycle ``k``'s evaluation: the per-cycle curves so far, each mode's
    trajectories, and the filter's corrections."""
    from stlctl.loop.report import cycle_rows

    plots, steps = ctx.run.plots, ctx.steps
    plot_cycles(cycle_rows(ctx.run), plots / "cycles.png")
    for mode, eps in episodes.items():
        states = np.stack([e.held(steps) for e in eps])
        ok = robustness_of(ctx.spec, ctx.robot, states) > 0
        plot_trajectories(ctx.spec, ctx.robot, states, ok, plots / f"cycle{k:03d}_{mode}.png",
                          f"cycle {k}, {'with' if mode == 'cbf' else 'without'} filter: {ok.mean():.0%} satisfied")
        if mode == "cbf":
            plot_corrections([e.filter_infos for e in eps], plots / f"cycle{k:03d}_cbf_corrections.png")


def _save(fig: Any, path: Path) -> Path:
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
