"""Latency of one CBF filter step (stlctl.safety.CBFFilter) on the paper's two shapes.

    PYTHONPATH=. .venv/bin/python benchmarks/cbf.py [--steps 2000] [--cvxpy-steps 300] [--out docs/benchmarks/cbf.md]

Shapes: Baxter (n = 14, m = 7; specs/baxter_pick_place.stl: 2 affine rows + 1 convex ball row on
the forward-kinematics tool point, and a 5-row variant adding an affine tilt row and a concave
workspace ball), fire-fighting (n = 12, m = 6; specs/firefighting.stl: 3 pairwise-distance convex
rows + 12 arena faces). The model is stlctl.learn.DynamicsModel at the paper's size
(2 x 128, dropout 0.05; untrained, standardised on synthetic transitions so its predictions are
small steps), with ``dynamics = model.fg`` and a covariance from N_z = 20 dropout samples, through
``model.filter_callables``: its numpy snapshot (default) or torch (``model.fg``/``model.moments``). Every
step is timed end to end (``info['total_ms']``) with its breakdown. "solve every step" disables the
pre-check that returns a nominal control that already meets every row without calling the solver
(the worst case); "default" is the filter as shipped on the same states. One torch thread.
"""

from __future__ import annotations

import argparse
import os
import platform
import subprocess
import time
from pathlib import Path

import numpy as np
import torch

from stlctl.learn import DynamicsModel
from stlctl.robots.descriptor import load_robot
from stlctl.safety import CBFConfig, CBFFilter
from stlctl.spec import load_spec, parse_spec

ROOT = Path(__file__).resolve().parents[1]
PARTS = ("dynamics_ms", "jacobian_ms", "covariance_ms", "assemble_ms", "solve_ms", "polish_ms")
BAXTER_EXTRA = "     and G[0, 6s] (tilt <= 30deg)\n     and G[0, 6s] (norm(p - [0.3, 0.3, 0.0]) <= 0.9)\n"


def stand_in_model(robot, X: np.ndarray, dX: np.ndarray, seed: int = 0) -> DynamicsModel:
    torch.manual_seed(seed)
    model = DynamicsModel(robot.n_state, robot.n_control, (128, 128), 0.05, robot.sincos_pairs)
    U = torch.as_tensor(np.random.default_rng(seed).uniform(robot.u_low, robot.u_high, (len(X), robot.n_control)))
    Xt = torch.as_tensor(X)
    model.set_normalisation(Xt.float(), U.float(), (Xt + torch.as_tensor(dX)).float())
    return model.eval()


def baxter_states(robot, rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = np.array(robot.init["low"]), np.array(robot.init["high"])
    X = rng.uniform(lo, hi, (k, 14))
    X[:, :7] += rng.normal(0.0, 0.25, (k, 7))       # spread around the start posture
    X[:, 7:] = rng.normal(0.0, 0.5, (k, 7))
    dX = np.concatenate([X[:, 7:] * robot.dt, rng.normal(0.0, 0.3, (k, 7))], 1)
    return X, dX


def fleet_states(robot, rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray]:
    X = np.zeros((k, 12))
    centre = rng.uniform([1.0, 2.0], [9.0, 8.0], (k, 2))
    dX = np.zeros((k, 12))
    for i in range(3):                              # three robots close together: distance rows matter
        p = centre + rng.normal(0.0, 0.5, (k, 2))
        th = rng.uniform(-np.pi, np.pi, k)
        X[:, 4 * i:4 * i + 4] = np.c_[p, np.sin(th), np.cos(th)]
        v = rng.uniform(0, 0.75, k) * robot.dt
        dX[:, 4 * i:4 * i + 2] = np.c_[v * np.cos(th), v * np.sin(th)]
    return X, dX


def shape(name: str, robot, barriers, X, dX, rng, args, weights=None) -> list[tuple[str, dict]]:
    """All variants of one shape, interleaved step by step so that they share the machine's load."""
    model = stand_in_model(robot, X, dX)
    callables = {"numpy": model.filter_callables(n_z=20, fast=True),
                 "torch": model.filter_callables(n_z=20, generator=torch.Generator().manual_seed(1), fast=False)}
    U = rng.uniform(robot.u_low, robot.u_high, (len(X), robot.n_control))
    slow = max(1, args.steps // args.cvxpy_steps)
    # (backend, Jacobian, pre-check, model path, run every k-th step)
    variants = [("clarabel", "central", False, "numpy", 1), ("clarabel", "central", True, "numpy", 1),
                ("clarabel", "central", False, "torch", 1), ("clarabel", "autograd", False, "numpy", slow),
                ("cvxpy", "central", False, "numpy", slow)]
    filters = [CBFFilter(barriers, robot, *callables[path], CBFConfig(backend=be, jacobian=jac, skip_if_safe=skip,
                                                                    weights=weights))
               for be, jac, skip, path, _ in variants]
    rec = [{"total": [], "cpu": [], "solved": 0, **{p: [] for p in PARTS}} for _ in variants]
    for i in range(args.steps + args.steps // 10):          # the first 10 % warm up and are dropped
        k = i % len(X)
        for v, filt, r in zip(variants, filters, rec, strict=True):
            if i % v[4]:
                continue
            c0 = time.process_time()
            _, info = filt.certify(X[k], U[k], 0)
            cpu = (time.process_time() - c0) * 1e3
            if i < args.steps // 10:
                continue
            r["total"].append(info["total_ms"])
            r["cpu"].append(cpu)
            r["solved"] += info["solve_ms"] > 0
            for p in PARTS:
                r[p].append(info[p])
    rows = []
    for (be, jac, skip, path, _), r in zip(variants, rec, strict=True):
        tot = np.array(r["total"])
        out = {"median": float(np.median(tot)), "p99": float(np.percentile(tot, 99)),
               "cpu": float(np.median(r["cpu"])), "solved": r["solved"] / len(tot)}
        out.update({p: float(np.median(r[p])) for p in PARTS})
        default = be == "clarabel" and jac == "central" and skip and path == "numpy"
        label = (f"{name} | {len(barriers)} | {be} | {jac} | {path} | "
                 f"{'pre-check' if skip else 'every step'}{' **(default)**' if default else ''}")
        rows.append((label, out))
        print(_row(label, out), flush=True)
    return rows


HEADER = ("| shape | rows | backend | Jacobian | model | solver called | median ms | p99 ms | CPU median | "
          "solved | dynamics | Jacobian | covariance | assemble | solve | polish |\n|" + "---|" * 16)


NOTES = """
Reading the columns:

- *Jacobian* is the robot's signal maps: one batched forward pass of `h` over `2c + 2` states
  (`c` = state components the barrier signals read: 6 for Baxter's tool point). On Baxter it is the
  torch forward kinematics and the largest part; the 5-row variant pays it twice, because `p`
  and `tilt` are separate maps that each run the whole chain. `autograd` (`torch.func.jacrev`) is
  the exact alternative, 7-10x slower at these sizes.
- *dynamics* + *covariance* are the model: `model.filter_callables` runs a numpy snapshot of the
  `DynamicsModel` (deterministic row + 20 dropout rows in one batch; the covariance then only
  forms `F_k + G_k u`). The `torch` rows use `model.fg` + `model.moments` instead.
- *solve* is Clarabel's own `DefaultSolver.update` + `solve` on matrices built once (fast path) or
  cvxpy's whole `Problem.solve` (reference; about 1.5-2 ms of wrapper per call).
- *pre-check*: the shipped default returns the nominal control without calling the solver when it
  already meets every row (then it is the exact optimum); "solved" is the share of steps that
  still called the solver on these (random) states and controls.
- The machine is a shared 2-core VM: medians moved by +-30 % between runs at the same code.
"""


def _row(label: str, r: dict) -> str:
    return (f"| {label} | {r['median']:.3f} | {r['p99']:.3f} | {r['cpu']:.3f} | {100 * r['solved']:.0f}% | "
            + " | ".join(f"{r[p]:.3f}" for p in PARTS) + " |")


def machine() -> str:
    try:
        out = subprocess.run(["lscpu"], capture_output=True, text=True, check=True).stdout
        model = next(line.split(":", 1)[1].strip() for line in out.splitlines() if line.startswith("Model name"))
    except (OSError, subprocess.CalledProcessError, StopIteration):
        model = platform.processor() or "unknown CPU"
    import clarabel
    import cvxpy
    return (f"{model}, {torch.get_num_threads()} torch thread, Python {platform.python_version()}, "
            f"torch {torch.__version__}, clarabel {clarabel.__version__}, cvxpy {cvxpy.__version__}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=2000)
    ap.add_argument("--cvxpy-steps", type=int, default=300)
    ap.add_argument("--out", type=Path, default=ROOT / "docs" / "benchmarks" / "cbf.md")
    args = ap.parse_args()
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    print(HEADER)
    rows = []
    bax = load_robot("baxter")
    spec_path = ROOT / "specs" / "baxter_pick_place.stl"
    X, dX = baxter_states(bax, rng, 500)
    bars = load_spec(spec_path, bax).barriers
    rows += shape("baxter", bax, bars, X, dX, rng, args)
    bars5 = parse_spec(spec_path.read_text() + BAXTER_EXTRA, "baxter+", bax.signal_dims(), bax.dt).barriers
    rows += shape("baxter + tilt + workspace", bax, bars5, X, dX, rng, args)
    ff = load_robot("firefighting")
    X, dX = fleet_states(ff, rng, 500)
    w = tuple(0.03 if name.startswith("omega") else 1.0 for name in ff.control_names)
    rows += shape("firefighting", ff, load_spec(ROOT / "specs" / "firefighting.stl", ff).barriers, X, dX, rng,
                  args, weights=w)
    load = " / ".join(f"{v:.2f}" for v in os.getloadavg())
    text = (f"# CBF filter step latency\n\nMeasured {time.strftime('%Y-%m-%d %H:%M')} with `benchmarks/cbf.py "
            f"--steps {args.steps} --cvxpy-steps {args.cvxpy_steps}` on: {machine()}; load average at the end "
            f"{load} (the machine is shared).\n\nTimes in ms. Median and p99 are wall-clock of the whole "
            "`certify` call; CPU median is this process's CPU time per call (what the step costs without "
            "other processes competing for the cores); breakdown columns are medians of each part. The "
            "variants of a shape run interleaved, step by step, so they see the same load. The paper "
            "(Gurobi, i7 3.5 GHz): 30 ms Baxter, 10 ms fire-fighting. Goal: <= 1 ms median on Baxter.\n\n"
            + HEADER + "\n" + "\n".join(_row(*r) for r in rows) + "\n" + NOTES)
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(text)
    print(f"\nwritten {args.out}")


if __name__ == "__main__":
    main()
