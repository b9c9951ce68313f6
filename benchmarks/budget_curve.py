"""Success and unsafe rate after each cycle against the initial exploration budget ``n_init_runs``.

Reads finished (or partly finished) run directories, groups them by their recorded
``n_init_runs``, and prints one markdown table (per budget and cycle: system runs, success and
unsafe with the filter as mean and min-max over seeds, collected runs that violated a row) and
writes a PNG with one line per run. Nothing is trained here: every number comes from the runs'
own ``cycles/NNN/eval.json`` and ``collection.json``.

    python benchmarks/budget_curve.py RUN_DIR... [--png docs/img/budget_curve.png]
"""

from __future__ import annotations

import argparse
import json
from collections import defaultdict
from pathlib import Path
from typing import Any

import yaml


def read_run(path: Path) -> dict[str, Any]:
    """``{n_init, seed, cycles: [{cycle, system_runs, success, unsafe, violated, collected}]}`` of a run."""
    cfg = yaml.safe_load((path / "config.yaml").read_text())["train"]
    collection = json.loads((path / "collection.json").read_text()) if (path / "collection.json").is_file() else {}
    cycles = []
    for f in sorted(path.glob("cycles/*/eval.json")):
        e = json.loads(f.read_text())
        col = collection.get(str(e["cycle"]), {})
        cycles.append({"cycle": e["cycle"], "system_runs": e["system_runs"],
                       "success": e["cbf"]["success_rate"], "unsafe": e["cbf"]["unsafe_rate"],
                       "violated": col.get("violated"), "collected": col.get("runs")})
    init = collection.get("0", {})
    return {"path": path, "n_init": int(cfg["n_init_runs"]), "seed": int(cfg["seed"]), "cycles": cycles,
            "init_violated": init.get("violated"), "init_runs": init.get("runs")}


def spread(vals: list[float]) -> str:
    pct = [100 * v for v in vals]
    mean = sum(pct) / len(pct)
    return f"{mean:.0f}" if min(pct) == max(pct) else f"{mean:.0f} ({min(pct):.0f}-{max(pct):.0f})"


def table(runs: list[dict[str, Any]]) -> str:
    """Per budget and cycle, over the runs that evaluated that cycle."""
    by: dict[tuple[int, int], list[dict[str, Any]]] = defaultdict(list)
    seeds: dict[tuple[int, int], list[int]] = defaultdict(list)
    for r in runs:
        for c in r["cycles"]:
            by[(r["n_init"], c["cycle"])].append(c)
            seeds[(r["n_init"], c["cycle"])].append(r["seed"])
    lines = ["| n_init_runs | cycle | seeds | system runs | success with filter % | unsafe with filter % "
             "| collected runs that violated a row |",
             "|---:|---:|---|---:|---:|---:|---:|"]
    for (n, k), cs in sorted(by.items()):
        viol = [c["violated"] for c in cs if c["violated"] is not None]
        col = [c["collected"] for c in cs if c["collected"] is not None]
        vtxt = f"{sum(viol)} of {sum(col)}" if col else "-"
        sr = sorted({c["system_runs"] for c in cs})
        lines.append(f"| {n} | {k} | {' '.join(map(str, sorted(seeds[(n, k)])))} | {'-'.join(map(str, sr))} "
                     f"| {spread([c['success'] for c in cs])} | {spread([c['unsafe'] for c in cs])} | {vtxt} |")
    return "\n".join(lines)


def plot(runs: list[dict[str, Any]], png: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    budgets = sorted({r["n_init"] for r in runs})
    colours = dict(zip(budgets, plt.get_cmap("viridis")([i / max(1, len(budgets) - 1) * 0.9
                                                         for i in range(len(budgets))]), strict=True))
    fig, (ax_s, ax_u) = plt.subplots(1, 2, figsize=(10, 4), sharex=True)
    for r in sorted(runs, key=lambda r: (r["n_init"], r["seed"])):
        # x = cycle (the last cycle collects nothing, so system runs would not separate it), nudged
        # per budget so that lines of equal values stay visible
        x = [c["cycle"] + 0.06 * (budgets.index(r["n_init"]) - (len(budgets) - 1) / 2) for c in r["cycles"]]
        first = r["seed"] == min(q["seed"] for q in runs if q["n_init"] == r["n_init"])
        kw = {"color": colours[r["n_init"]], "marker": "o", "ms": 3, "lw": 1.2, "alpha": 0.85,
              "label": f"n_init_runs = {r['n_init']}" if first else None}
        ax_s.plot(x, [100 * c["success"] for c in r["cycles"]], **kw)
        ax_u.plot(x, [100 * c["unsafe"] for c in r["cycles"]], **kw)
    ax_s.axhline(95, color="grey", ls=":", lw=1)
    cycles = sorted({c["cycle"] for r in runs for c in r["cycles"]})
    for ax in (ax_s, ax_u):
        ax.set_xticks(cycles)
    ax_s.set(xlabel="cycle", ylabel="success with the filter (%)", ylim=(-3, 103))
    ax_u.set(xlabel="cycle", ylabel="unsafe with the filter (%)", ylim=(-3, 103))
    ax_s.legend(fontsize=8, loc="lower right")
    fig.suptitle("Success and unsafe rate after each cycle (one line per seed), by initial budget; system runs "
                 "after cycle k: n_init_runs + 20 min(k, K - 1)", fontsize=9)
    fig.tight_layout()
    png.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(png, dpi=110)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run directories (or their kept records)")
    ap.add_argument("--png", type=Path, default=Path("docs/img/budget_curve.png"))
    a = ap.parse_args()
    runs = [read_run(p) for p in a.runs if (p / "config.yaml").is_file()]
    print(table(runs))
    for r in sorted(runs, key=lambda r: (r["n_init"], r["seed"])):
        if r["init_runs"]:
            print(f"- n_init_runs {r['n_init']}, seed {r['seed']}: {r['init_violated']} of {r['init_runs']} "
                  f"initial runs violated a row; {r['path']}")
    plot(runs, a.png)
    print(f"plot: {a.png}")


if __name__ == "__main__":
    main()
