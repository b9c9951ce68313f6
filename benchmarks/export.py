"""Per-step latency of an exported controller (numpy + clarabel, no torch) against the package's.

    .venv/bin/python benchmarks/export.py [--run RUN] [--steps 2000]

Without ``--run`` it trains a point-mass (or ``--robot baxter``) run with the default network sizes (LSTM 3 x 64, model
2 x 128) but almost no training (the latency does not depend on how well it was trained), exports
it, and times ``act(x)`` with and without the filter over runs of 20 states that head for the
obstacle (so the filter's rows are active and it solves QPs). The exported controller runs in a
subprocess in which torch cannot be imported. Prints a table (milliseconds per step).
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TIMING = """
import sys, json, time
import numpy as np
sys.modules["torch"] = None
sys.path.insert(0, sys.argv[1])
from stlctl_controller import Controller
c = Controller.load(sys.argv[1])
states = np.load(sys.argv[2])
out = {}
for use in (True, False):
    ms = []
    for ep in states:
        c.reset(seed=0)
        for x in ep:
            t0 = time.perf_counter(); c.act(x, filter=use); ms.append((time.perf_counter() - t0) * 1e3)
    out[str(use)] = ms
print(json.dumps(out))
"""
QUICK = ["--set", "n_init_runs=8", "--set", "runs_per_cycle=2", "--set", "eval_episodes=2",
         "--set", "model.max_epochs=3", "--set", "improve.n_rollouts=16", "--set", "improve.max_iterations=2",
         "--set", "improve.min_iterations=1", "--set", "improve.val_size=8", "--set", "improve.val_every=1"]


def states(runs: int, robot: str, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    if robot == "baxter":  # starts from the robot's own distribution, joints wandering off (the filter works)
        import stlctl
        from stlctl.api.authoring import sample_starts

        eps = []
        for x in sample_starts(stlctl.load_robot("baxter"), runs, seed):
            ep = [x]
            for _ in range(19):
                x = x.copy()
                x[:7] += rng.normal(0.0, 0.05, 7)
                ep.append(x)
            eps.append(np.array(ep))
        return np.array(eps)
    eps = []
    for _ in range(runs):
        start = np.array([rng.uniform(-1.6, -1.2), rng.uniform(-0.3, 0.3)])
        path = start + np.linspace(0.0, 1.0, 20)[:, None] * (np.array([0.1, 0.0]) - start)
        eps.append(np.hstack([path, np.gradient(path, axis=0) / 0.25]))
    return np.array(eps)


def in_package(run: Path, xs: np.ndarray) -> dict[str, list[float]]:
    import stlctl

    c = stlctl.Controller.load(run)
    out = {}
    for use in (True, False):
        ms = []
        for ep in xs:
            c.reset(seed=0)
            for x in ep:
                t0 = time.perf_counter()
                c.act(x, filter=use)
                ms.append((time.perf_counter() - t0) * 1e3)
        out[str(use)] = ms
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--run", type=Path, help="a trained run (default: a quick point-mass run)")
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--robot", choices=["point_mass", "baxter"], default="point_mass",
                    help="the robot of the quick run (and of the states)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp())
    run = args.run
    if run is None:
        spec = {"point_mass": "point_mass_reach", "baxter": "baxter_pick_place"}[args.robot]
        run = tmp / "run"
        subprocess.run([sys.executable, "-m", "stlctl", "train", spec, "--robot", args.robot,
                        "--run", str(run), "--cycles", "1", *QUICK], check=True,
                       capture_output=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    from stlctl.export import export_run

    out = export_run(run, tmp / "ctrl")
    xs = states(max(1, args.steps // 20), args.robot)
    np.save(tmp / "x.npy", xs)
    res = subprocess.run([sys.executable, "-c", TIMING, str(out), str(tmp / "x.npy")], check=True,
                         capture_output=True, text=True)
    exported, package = json.loads(res.stdout), in_package(run, xs)
    meta = json.loads((out / "controller.json").read_text())
    p = meta["policy"]
    print(f"robot {meta['robot']}, policy LSTM {p['layers']} x {p['H']}, {xs.size // xs.shape[-1]} steps, "
          f"{meta['filter']['R'] if meta['filter'] else 0} barrier rows")
    print("| act | exported median | exported p99 | package median | package p99 |")
    print("|---|---|---|---|---|")
    for use, label in (("False", "policy only (filter=False)"), ("True", "policy + filter")):
        e, k = np.array(exported[use]), np.array(package[use])
        print(f"| {label} | {np.median(e):.3f} ms | {np.percentile(e, 99):.3f} ms | {np.median(k):.3f} ms | "
              f"{np.percentile(k, 99):.3f} ms |")


if __name__ == "__main__":
    main()
