"""How each cost of stlctl grows with the fleet: fire fighting with 3, 6 and 12 Create 2 robots.

    PYTHONPATH=. .venv/bin/python benchmarks/scale.py [--sizes 3 6 12] [--repeats 3] [--out FILE]
    PYTHONPATH=. .venv/bin/python benchmarks/scale.py --reference 100   # the scripted reference instead

Per fleet (robots/firefighting{,6,12}.yaml, specs/firefighting{,6,12}.stl, the descriptors'
``train:`` settings, one torch thread):

* physics: control steps per second of the PyBullet fleet (40 physics substeps each) under
  uniform random controls;
* model fit: ``train_model`` on a fixed small data set (``--runs`` runs of 45 steps of the scripted
  reference of tests/reference/fleet.py with Gaussian control noise: realistic states, robots
  passing each other) for a fixed ``--epochs`` (no early stop), so every size does the same work;
* policy iteration: one step of ``improve_policy`` (Alg. 2: M = 200 rollouts of 45 steps through
  that model, sound robustness of the whole spec, backward, Adam), median over ``--iters``;
* filter step: ``CBFFilter.from_model`` on that model with the descriptor's cbf settings, on every
  state of the data set with the reference's (noisy) control as nominal: median and p99 of
  ``certify`` end to end, as shipped (pre-check) and with the solver called on every step.

Each measurement is repeated ``--repeats`` times; the table gives the median over repeats of
each repeat's median (p99: the median of the p99s) and, for the model fit, the minimum. The
load average before and after goes with the table: the machine is shared.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

import stlctl.safety.cbf as cbf_module
from stlctl.learn import DynamicsModel, ImproveConfig, LSTMPolicy, Transitions, improve_policy, train_model
from stlctl.learn.improve import pool_sampler
from stlctl.loop.config import TrainConfig, resolve
from stlctl.robots.descriptor import load_robot
from stlctl.safety import CBFFilter
from stlctl.spec import load_spec
from stlctl.spec.robustness import compile_formula

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
from reference.fleet import PLANS, run_reference  # noqa: E402  (the scripted reference: a test fixture)

NOISE = np.array([0.15, 0.5])  # std of the control noise on [v, omega]: spread for the model data


def names(n: int) -> str:
    return "firefighting" if n == 3 else f"firefighting{n}"


def setup(n: int):
    robot = load_robot(names(n))
    spec = load_spec(ROOT / "specs" / f"{names(n)}.stl", robot)
    return robot, spec, resolve(robot.train, f"{robot.path}: train")


def physics(robot, steps: int, rng: np.random.Generator) -> tuple[float, float]:
    """Control steps per second (wall, CPU) under uniform random controls (from a sampled start)."""
    system = robot.make_system()
    try:
        system.reset(system.sample_initial_state(rng))
        U = rng.uniform(robot.u_low, robot.u_high, (steps, robot.n_control))
        t0, c0 = time.perf_counter(), time.process_time()
        for u in U:
            system.step(u)
        return steps / (time.perf_counter() - t0), steps / (time.process_time() - c0)
    finally:
        system.close()


def dataset(robot, runs: int, rng: np.random.Generator) -> tuple[Transitions, np.ndarray, np.ndarray, list]:
    """Noisy scripted-reference runs: transitions, and (state, nominal control, step) triples."""
    make_plan, steps = PLANS[robot.name]
    system = robot.make_system()
    X, U, Xn, starts = [], [], [], []
    try:
        for _ in range(runs):
            x0 = system.sample_initial_state(rng)
            starts.append(x0)
            ctrl, x = make_plan(robot, x0), system.reset(x0)
            for _ in range(steps):
                u = ctrl(x) + rng.normal(0.0, 1.0, robot.n_control) * np.tile(NOISE, robot.n_control // 2)
                u = np.clip(u, robot.u_low, robot.u_high)
                xn = system.step(u)
                X.append(x), U.append(u), Xn.append(xn)
                x = xn
    finally:
        system.close()
    f = lambda a: torch.tensor(np.asarray(a), dtype=torch.float32)  # noqa: E731
    t_index = np.tile(np.arange(steps), runs)
    return Transitions(f(X), f(U), f(Xn)), np.asarray(X), np.asarray(U), [t_index, np.asarray(starts)]


def fit(robot, cfg: TrainConfig, data: Transitions, epochs: int) -> tuple[float, float, DynamicsModel]:
    m = cfg.model
    torch.manual_seed(0)
    model = DynamicsModel(robot.n_state, robot.n_control, m.hidden, m.dropout, robot.sincos_pairs)
    mcfg = type(m)(**{**m.__dict__, "max_epochs": epochs, "patience": epochs + 1})
    t0, c0 = time.perf_counter(), time.process_time()
    train_model(model, data, mcfg, seed=0)
    return time.perf_counter() - t0, time.process_time() - c0, model


def policy_iteration(robot, spec, cfg: TrainConfig, model: DynamicsModel, data: Transitions,
                     starts: np.ndarray, iters: int) -> tuple[float, float]:
    """Median wall and CPU seconds of one improvement step (first step and validation dropped)."""
    p = cfg.policy
    torch.manual_seed(0)
    policy = LSTMPolicy(robot.n_state, robot.n_control, robot.u_low, robot.u_high, p.layers, p.width, p.head_gain)
    policy.set_normalisation(data.X.mean(0), data.X.std(0), p.min_std)
    ic = cfg.improve
    icfg = type(ic)(**{**ic.__dict__, "max_iterations": iters + 1, "val_every": 10 ** 6,
                       "min_iterations": 10 ** 6})
    assert isinstance(icfg, ImproveConfig)
    stamps = [(time.perf_counter(), time.process_time())]
    improve_policy(policy, model, spec, robot, pool_sampler(starts), icfg,
                   progress=lambda *_: stamps.append((time.perf_counter(), time.process_time())))
    d = np.diff(np.asarray(stamps), axis=0)[1:-1]
    for q in model.parameters():
        q.requires_grad_(True)
    return float(np.median(d[:, 0])), float(np.median(d[:, 1]))


def filter_steps(robot, spec, cfg: TrainConfig, model: DynamicsModel, X: np.ndarray, U: np.ndarray,
                 T: np.ndarray, skip: bool) -> dict[str, float]:
    cb = type(cfg.cbf)(**{**cfg.cbf.__dict__, "skip_if_safe": skip})
    filt = CBFFilter.from_model(spec.barriers, robot, model, cb)
    ms, cpu, infeasible, solved, in_box = [], [], 0, 0, True
    for i, (x, u, t) in enumerate(zip(X, U, T, strict=True)):
        c0 = time.process_time()
        u_safe, info = filt.certify(x, u, int(t))
        if i >= len(X) // 10:                       # the first 10 % warm up
            ms.append(info["total_ms"])
            cpu.append((time.process_time() - c0) * 1e3)
        infeasible += info["infeasible"]
        solved += info["solve_ms"] > 0
        in_box &= bool(np.all(u_safe >= robot.u_low) and np.all(u_safe <= robot.u_high))
    return {"median": float(np.median(ms)), "cpu": float(np.median(cpu)), "p99": float(np.percentile(ms, 99)),
            "infeasible": infeasible / len(X),
            "solved": solved / len(X), "in_box": float(in_box), "rows": filt.R}


def measure(n: int, args) -> dict[str, float]:
    robot, spec, cfg = setup(n)
    rng = np.random.default_rng(0)
    data, X, U, (T, starts) = dataset(robot, args.runs, rng)
    out: dict[str, list[float]] = {}
    fit(robot, cfg, data, 1)  # warm-up: the first train_model in a process pays ~5 s of torch start-up
    for _ in range(args.repeats):
        wall, cpu = physics(robot, args.physics_steps, rng)
        out.setdefault("physics", []).append(wall)
        out.setdefault("physics_cpu", []).append(cpu)
        wall, cpu, model = fit(robot, cfg, data, args.epochs)
        out.setdefault("fit", []).append(wall)
        out.setdefault("fit_cpu", []).append(cpu)
        wall, cpu = policy_iteration(robot, spec, cfg, model, data, starts, args.iters)
        out.setdefault("iter", []).append(wall)
        out.setdefault("iter_cpu", []).append(cpu)
        for skip in (True, False):
            f = filter_steps(robot, spec, cfg, model.eval(), X, U, T, skip)
            for k, v in f.items():
                out.setdefault(f"filter_{'default' if skip else 'solve'}_{k}", []).append(v)
    res = {k: float(np.median(v)) for k, v in out.items()}
    res["fit_min"], res["fit_cpu_min"] = float(np.min(out["fit"])), float(np.min(out["fit_cpu"]))
    res.update(n=n, controls=robot.n_control, pair_rows=n * (n - 1) // 2, transitions=len(data))
    return res


def reference(n: int, starts: int) -> str:
    """The scripted reference from ``starts`` sampled starts (seed 2024): satisfied share and robustness."""
    robot, spec, _ = setup(n)
    make = PLANS[robot.name][0]
    rob = compile_formula(spec.formula)
    system, rng = robot.make_system(), np.random.default_rng(2024)
    try:
        xs = [run_reference(robot, system.sample_initial_state(rng), system=system) for _ in range(starts)]
    finally:
        system.close()
    rho = rob(robot.signals_of(torch.as_tensor(np.stack(xs)))).numpy()
    return (f"| {n} | {make.__name__} | {int((rho > 0).sum())}/{starts} | {rho.min():.3f} | "
            f"{np.median(rho):.3f} |")


HEADER = ("| robots | controls | rows (pairs + arena) | physics steps/s (wall / CPU) | "
          "model fit s (wall min / median / CPU min) | "
          "policy iteration ms (wall / CPU) | filter default ms (median / p99 / CPU median) | solver called | "
          "filter solve-every-step ms (median / p99 / CPU median) | infeasible | in box |\n|" + "---|" * 11)


def row(r: dict[str, float]) -> str:
    return (f"| {r['n']} | {r['controls']} | {int(r['filter_default_rows'])} ({r['pair_rows']} + "
            f"{int(r['filter_default_rows']) - r['pair_rows']}) | {r['physics']:.0f} / {r['physics_cpu']:.0f} | "
            f"{r['fit_min']:.2f} / {r['fit']:.2f} / {r['fit_cpu_min']:.2f} | "
            f"{1e3 * r['iter']:.0f} / {1e3 * r['iter_cpu']:.0f} | "
            f"{r['filter_default_median']:.3f} / {r['filter_default_p99']:.3f} / {r['filter_default_cpu']:.3f} | "
            f"{100 * r['filter_default_solved']:.0f}% | {r['filter_solve_median']:.3f} / "
            f"{r['filter_solve_p99']:.3f} / {r['filter_solve_cpu']:.3f} | {100 * r['filter_solve_infeasible']:.1f}% | "
            f"{'yes' if r['filter_solve_in_box'] == 1.0 else 'NO'} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", type=int, nargs="+", default=[3, 6, 12])
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--runs", type=int, default=20, help="reference runs in the fixed data set")
    ap.add_argument("--epochs", type=int, default=30)
    ap.add_argument("--iters", type=int, default=12)
    ap.add_argument("--physics-steps", type=int, default=300)
    ap.add_argument("--reference", type=int, default=0, metavar="STARTS",
                    help="instead: run the scripted reference from STARTS starts per size (classical robustness)")
    ap.add_argument("--prune-min-rows", type=int, default=None, metavar="R",
                    help="override stlctl.safety.cbf.PRUNE_MIN_ROWS (huge: every row in the program, as before)")
    ap.add_argument("--out", type=Path, default=None, help="also write the table to this file")
    args = ap.parse_args()
    torch.set_num_threads(1)
    if args.prune_min_rows is not None:
        cbf_module.PRUNE_MIN_ROWS = args.prune_min_rows
    if args.reference:
        print("| robots | reference | satisfied | min robustness | median robustness |\n|---|---|---|---|---|")
        for n in args.sizes:
            print(reference(n, args.reference), flush=True)
        return
    load0 = os.getloadavg()
    lines = [HEADER]
    print(HEADER, flush=True)
    for n in args.sizes:
        lines.append(row(measure(n, args)))
        print(lines[-1], flush=True)
    load1 = os.getloadavg()
    tail = (f"load average before {load0[0]:.2f} / {load0[1]:.2f} / {load0[2]:.2f}, after "
            f"{load1[0]:.2f} / {load1[1]:.2f} / {load1[2]:.2f} ({os.cpu_count()} CPUs); "
            f"repeats {args.repeats}, data {args.runs} runs x 45 steps, {args.epochs} epochs, "
            f"{args.iters} iterations")
    print(tail)
    if args.out:
        args.out.write_text("\n".join(lines + ["", tail]) + "\n")


if __name__ == "__main__":
    main()
