"""The figure and stlctl's side of benchmarks/baselines.py: success / unsafe rate vs system runs.

    PYTHONPATH=. .venv/bin/python benchmarks/baselines_plot.py RESULTS.json... --stlctl RUN... \\
        [--png docs/benchmarks/img/baselines.png]

``RESULTS.json``: what ``benchmarks/baselines.py --out`` wrote. ``RUN``: stlctl run directories
(``runs/<name>`` or the kept records under ``docs/runs/<name>``); each cycle's ``eval.json`` gives
a point at that cycle's system runs, with and without the filter (``system_runs`` as recorded).
The baselines' starts are those of the last cycle of the stlctl run with the same seed; earlier
cycles were evaluated on other starts from the same distribution (``Seeds(seed).evaluation(k)``).
Prints stlctl's table (markdown) and writes one row of two panels (success, unsafe) per task.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import matplotlib
import matplotlib.ticker

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import yaml  # noqa: E402

TASK_OF_ROBOT = {"unicycle": "unicycle", "firefighting": "firefighting"}
STYLE = {("ppo", "terminal"): ("tab:blue", "-"), ("ppo", "dense"): ("tab:blue", "--"),
         ("sac", "terminal"): ("tab:orange", "-"), ("sac", "dense"): ("tab:orange", "--")}


def stlctl_points(run: Path, seeds: set[int]) -> list[dict]:
    """One record per evaluated cycle of a stlctl run directory (``seeds``: the baselines')."""
    cfg = yaml.safe_load((run / "config.yaml").read_text())
    task, seed = TASK_OF_ROBOT.get(Path(str(cfg["robot"])).stem, cfg["robot"]), int(cfg["train"]["seed"])
    cycles = int(cfg["train"]["cycles"])
    out = []
    for path in sorted((run / "cycles").glob("*/eval.json")):
        ev = json.loads(path.read_text())
        k = int(ev["cycle"])
        out.append({"task": task, "run": run.name, "seed": seed, "cycle": k, "runs": int(ev["system_runs"]),
                    "same_starts": k == cycles and seed in seeds, "success": ev["no_cbf"]["success_rate"],
                    "unsafe": ev["no_cbf"]["unsafe_rate"], "cbf_success": ev["cbf"]["success_rate"],
                    "cbf_unsafe": ev["cbf"]["unsafe_rate"]})
    return out


def stlctl_table(points: list[dict]) -> str:
    rows = ["| task | run | seed | cycle | system runs | starts | success w/o filter | unsafe w/o filter | "
            "success w/ filter | unsafe w/ filter |", "|" + "---|" * 10]
    for p in points:
        starts = "the baselines'" if p["same_starts"] else "cycle's own"
        rows.append(f"| {p['task']} | {p['run']} | {p['seed']} | {p['cycle']} | {p['runs']} | {starts} | "
                    f"{p['success']:.0%} | {p['unsafe']:.0%} | {p['cbf_success']:.0%} | {p['cbf_unsafe']:.0%} |")
    return "\n".join(rows)


def plot(records: list[dict], points: list[dict], png: Path) -> None:
    tasks = [t for t in ("unicycle", "firefighting") if any(r["task"] == t for r in records + points)]
    fig, axes = plt.subplots(len(tasks), 2, figsize=(10, 3.4 * len(tasks)), squeeze=False)
    for row, task in zip(axes, tasks, strict=True):
        budget = next((r["budget"] for r in records if r["task"] == task), None)
        for ax, key, label in ((row[0], "success", "success rate"), (row[1], "unsafe", "unsafe rate")):
            for (algo, reward), (color, ls) in STYLE.items():
                rs = sorted((r for r in records if (r["task"], r["algo"], r["reward"]) == (task, algo, reward)),
                            key=lambda r: r["runs"])
                if rs:
                    ax.plot([r["runs"] for r in rs], [r[key] for r in rs], ls, color=color, marker=".",
                            label=f"SB3 {algo.upper()}, {reward} reward")
                    sh = [r for r in rs if "shield" in r]
                    if sh:
                        ax.plot([r["runs"] for r in sh], [r["shield"][key] for r in sh], color=color, ls="none",
                                marker="s" if reward == "terminal" else "D", ms=8, mfc="none",
                                label=f"SB3 {algo.upper()} {reward} + stlctl filter")
            ps = sorted((p for p in points if p["task"] == task), key=lambda p: (p["seed"], p["runs"]))
            for seed in sorted({p["seed"] for p in ps}):
                mine = [p for p in ps if p["seed"] == seed]
                first = seed == min(p["seed"] for p in ps)
                ax.plot([p["runs"] for p in mine], [p[key] for p in mine], ":", color="black", marker="o",
                        mfc="none", label="stlctl policy, no filter (per cycle)" if first else None)
                ax.plot([p["runs"] for p in mine], [p[f"cbf_{key}"] for p in mine], ":", color="tab:green",
                        marker="o", label="stlctl with its filter (per cycle)" if first else None)
            if budget:
                ax.axvline(budget, color="grey", lw=0.8)
                ax.text(budget, 0.5, "stlctl budget ", color="grey", fontsize=8, rotation=90, ha="right", va="center",
                        transform=ax.get_xaxis_transform())
            ax.set_xscale("log")
            ax.xaxis.set_major_formatter(matplotlib.ticker.ScalarFormatter())
            ax.set_ylim(-0.03, 1.03)
            ax.set_xlabel("system runs (episodes) used for training")
            ax.set_ylabel(label)
            ax.set_title(f"{task}: {label}", fontsize=10)
            ax.grid(alpha=0.3)
    handles = {h.get_label(): h for ax in axes.flat for h in ax.get_lines() if not h.get_label().startswith("_")}
    fig.legend(list(handles.values()), list(handles), fontsize=8, loc="lower center", ncol=3)
    fig.tight_layout(rect=(0, 0.05 + 0.03 * (len(handles) // 3), 1, 1))
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("results", nargs="+", type=Path)
    ap.add_argument("--stlctl", nargs="*", type=Path, default=[])
    ap.add_argument("--png", type=Path, default=Path("docs/benchmarks/img/baselines.png"))
    a = ap.parse_args()
    records = [r for f in a.results for r in json.loads(f.read_text())["records"]]
    points = [p for run in a.stlctl for p in stlctl_points(run, {r["seed"] for r in records})]
    print(stlctl_table(points))
    plot(records, points, a.png)
    print(f"wrote {a.png}")


if __name__ == "__main__":
    main()
