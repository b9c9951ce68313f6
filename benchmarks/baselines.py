"""Model-free baselines side by side: Stable-Baselines3 PPO and SAC on stlctl's Gymnasium bridge.

    PYTHONPATH=. .venv/bin/python benchmarks/baselines.py --quick                  # smoke test, ~1.5 min
    OMP_NUM_THREADS=1 PYTHONPATH=. .venv/bin/python benchmarks/baselines.py \\
        [--tasks unicycle firefighting] [--algos ppo sac] [--rewards terminal dense] [--seed 0] \\
        [--multiples 0.5 1 2 5 10 20] [--max-minutes ppo=9 sac=4.5] \\
        [--shield unicycle=RUN firefighting=RUN] [--shield-at 1] [--out FILE]
    PYTHONPATH=. .venv/bin/python benchmarks/baselines_plot.py FILE --stlctl RUN... --png PNG   # the figure

Needs ``pip install 'stlctl[baselines]'`` (Stable-Baselines3; a benchmark-only extra).

Per task (``unicycle``: specs/reach_avoid.stl on robots/unicycle.yaml; ``firefighting``:
specs/firefighting.stl on robots/firefighting.yaml), algorithm and reward (``stlctl.gym.make(...,
reward="terminal" | "dense")``), one SB3 agent is trained with SB3's default hyperparameters on the
environment, whose observation gets the normalised time ``t / T`` appended (the reward depends on
the whole run; a state-only MLP cannot know how much time is left) and whose action box is rescaled
to ``[-1, 1]``. stlctl's budget ``B`` (system runs: ``n_init_runs + runs_per_cycle * (cycles - 1)``
of the descriptor's resolved ``train:`` settings: 180 for the unicycle, 110 for fire fighting) sets
the checkpoints: after ``multiple * B`` training episodes the deterministic policy is evaluated on
stlctl's evaluation starts of the last cycle of the run with the same seed
(``evaluation_starts(Seeds(seed).evaluation(cycles))`` drawn through ``sample_initial_state`` as
``stlctl.loop.evaluate.evaluate`` draws them): success (final-step ``satisfied``) and unsafe
(``unsafe``) rates, stlctl eval's definitions without its emergency stop. ``--shield TASK=RUN``
also evaluates the checkpoints at ``--shield-at`` multiples, and the last one, through that stlctl
run's CBF filter (its last trained cycle), reseeded per episode as stlctl's ``cbf`` mode is.
Training stops at the last checkpoint or after ``--max-minutes`` of training (evaluation excluded);
the run count reached is then evaluated too.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium
import numpy as np
import torch
from gymnasium import spaces

from stlctl.gym import make
from stlctl.loop.config import TrainConfig, resolve
from stlctl.loop.seeds import Seeds, episode_seeds, evaluation_starts
from stlctl.robots.descriptor import RobotSpec, load_robot

ROOT = Path(__file__).resolve().parents[1]
TASKS = {"unicycle": ("reach_avoid.stl", "unicycle"), "firefighting": ("firefighting.stl", "firefighting")}


@dataclass
class Task:
    """A task with stlctl's budget and evaluation starts for one seed."""

    name: str
    spec: Path
    robot: RobotSpec
    cfg: TrainConfig
    seed: int

    @property
    def budget(self) -> int:
        """System runs of a whole stlctl run: the initial data and every cycle's collection but the last's."""
        return self.cfg.n_init_runs + self.cfg.runs_per_cycle * (self.cfg.cycles - 1)

    @property
    def eval_seed(self) -> int:
        """The evaluation seed of stlctl's last cycle of the run seeded ``seed``."""
        return Seeds(self.seed).evaluation(self.cfg.cycles)


def load_task(name: str, seed: int) -> Task:
    spec, robot_name = TASKS[name]
    robot = load_robot(robot_name)
    return Task(name, ROOT / "specs" / spec, robot, resolve(robot.train, f"{robot.path}: train"), seed)


def evaluation_x0s(robot: RobotSpec, eval_seed: int, n: int) -> list[np.ndarray]:
    """The ``n`` initial states ``stlctl.loop.evaluate.evaluate`` runs for ``eval_seed``, in its order."""
    system = robot.make_system()
    try:
        rng = evaluation_starts(eval_seed)
        return [system.sample_initial_state(rng) for _ in range(n)]
    finally:
        system.close()


class Shield(gymnasium.Wrapper):
    """Each action through a stlctl CBF filter (``certify(x, u, t)``) before the robot applies it."""

    def __init__(self, env: gymnasium.Env, safety_filter: Any) -> None:
        super().__init__(env)
        self.filter, self.x, self.t, self.corrected = safety_filter, None, 0, 0

    def reset(self, **kw: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kw)
        self.x, self.t = np.asarray(obs, np.float64), 0
        return obs, info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        u, info = self.filter.certify(self.x, np.asarray(action, np.float64), self.t)
        self.corrected += int(bool(info.get("modified")))
        obs, r, done, trunc, out = self.env.step(u)
        self.x, self.t = np.asarray(obs, np.float64), self.t + 1
        return obs, r, done, trunc, out


class WithTime(gymnasium.Wrapper):
    """Appends ``t / steps`` to the observation, so a memoryless policy knows how much time is left."""

    def __init__(self, env: gymnasium.Env) -> None:
        super().__init__(env)
        n = env.observation_space.shape[0]
        self.observation_space = spaces.Box(-np.inf, np.inf, (n + 1,), dtype=np.float32)
        self.steps = env.unwrapped.steps

    def _obs(self, obs: np.ndarray, t: int) -> np.ndarray:
        return np.append(obs, t / self.steps).astype(np.float32)

    def reset(self, **kw: Any) -> tuple[np.ndarray, dict]:
        obs, info = self.env.reset(**kw)
        return self._obs(obs, 0), info

    def step(self, action: np.ndarray) -> tuple[np.ndarray, float, bool, bool, dict]:
        obs, r, done, trunc, info = self.env.step(action)
        return self._obs(obs, info["t"]), r, done, trunc, info


def make_env(task: Task, reward: str, safety_filter: Any = None) -> gymnasium.Env:
    """The agent's view of the task: ``stlctl.gym`` (+ shield) + time in the observation + ``[-1, 1]`` actions."""
    env = make(task.spec, task.robot, reward=reward)
    if safety_filter is not None:
        env = Shield(env, safety_filter)
    return gymnasium.wrappers.RescaleAction(WithTime(env), -1.0, 1.0)


def rollout_stats(env: gymnasium.Env, policy: Any, x0s: list[np.ndarray], eval_seed: int | None = None) -> dict:
    """Success / unsafe rate and mean robustness of ``policy(obs) -> action`` from each start of ``x0s``;
    a shielded env's filter is reseeded per episode as stlctl's ``cbf`` evaluation mode reseeds it."""
    shield = next((e for e in _chain(env) if isinstance(e, Shield)), None)
    sat, unsafe, rho = [], [], []
    for i, x0 in enumerate(x0s):
        if shield is not None and eval_seed is not None:
            shield.filter.reseed(episode_seeds(eval_seed, i, "cbf")[1])
        obs, _ = env.reset(options={"x0": x0})
        done = False
        while not done:
            obs, _, done, _, info = env.step(policy(obs))
        sat.append(info["satisfied"])
        unsafe.append(info["unsafe"])
        rho.append(info["robustness"])
    return {"success": float(np.mean(sat)), "unsafe": float(np.mean(unsafe)), "mean_rho": float(np.mean(rho))}


def _chain(env: gymnasium.Env):
    while True:
        yield env
        if not hasattr(env, "env"):
            return
        env = env.env


def load_shield(run: str) -> Any:
    """The CBF filter of a stlctl run's last trained cycle."""
    from stlctl.loop.controller import SafeController

    return SafeController.from_run(run).filter


def train_and_evaluate(task: Task, algo: str, reward: str, multiples: list[float], max_minutes: float,
                       episodes: int, shield_run: str | None = None, shield_at: tuple[float, ...] = ()) -> list[dict]:
    """Train one SB3 agent; evaluate it at each checkpoint (through the shield too at the multiples
    ``shield_at`` and at the last checkpoint). One record per checkpoint."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback

    x0s = evaluation_x0s(task.robot, task.eval_seed, episodes)
    eval_env = make_env(task, "terminal")
    shield_env = make_env(task, "terminal", load_shield(shield_run)) if shield_run else None
    targets = sorted({max(1, round(m * task.budget)) for m in multiples})
    records: list[dict] = []
    clock = {"train": 0.0, "since": time.perf_counter()}

    shielded = {max(1, round(m * task.budget)) for m in shield_at}

    def checkpoint(model: Any, runs: int, steps: int, final: bool) -> None:
        clock["train"] += time.perf_counter() - clock["since"]
        t0 = time.perf_counter()
        policy = lambda obs: model.predict(obs, deterministic=True)[0]  # noqa: E731
        rec = {"task": task.name, "algo": algo, "reward": reward, "seed": task.seed, "runs": runs, "steps": steps,
               "multiple": runs / task.budget, "budget": task.budget, "train_s": round(clock["train"], 1),
               **rollout_stats(eval_env, policy, x0s)}
        if shield_env is not None and (final or runs in shielded):
            rec["shield"] = rollout_stats(shield_env, policy, x0s, task.eval_seed)
        rec["eval_s"] = round(time.perf_counter() - t0, 1)
        records.append(rec)
        print(json.dumps(rec), flush=True)
        clock["since"] = time.perf_counter()

    class Checkpoints(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.runs, self.todo = 0, list(targets)

        def _on_step(self) -> bool:
            self.runs += int(np.sum(self.locals["dones"]))
            out_of_time = clock["train"] + time.perf_counter() - clock["since"] > 60 * max_minutes
            while self.todo and self.runs >= self.todo[0]:
                self.todo.pop(0)
                checkpoint(self.model, self.runs, self.num_timesteps, not self.todo or out_of_time)
            if out_of_time and self.todo and self.runs > (records[-1]["runs"] if records else 0):
                checkpoint(self.model, self.runs, self.num_timesteps, True)  # how far it got
            return bool(self.todo) and not out_of_time

    torch.manual_seed(task.seed)
    Algo = {"ppo": PPO, "sac": SAC}[algo]
    model = Algo("MlpPolicy", make_env(task, reward), seed=task.seed, verbose=0, device="cpu")
    clock["since"] = time.perf_counter()
    model.learn(total_timesteps=(targets[-1] + 1) * eval_env.unwrapped.steps, callback=Checkpoints())
    for env in (eval_env, shield_env):
        if env is not None:
            env.close()
    return records


def table(records: list[dict]) -> str:
    head = "| task | algo | reward | system runs | x stlctl budget | env steps | train s | success | unsafe |"
    head += " mean rho | shielded success | shielded unsafe |\n|" + "---|" * 12
    rows = [head]
    for r in records:
        sh = r.get("shield")
        rows.append(f"| {r['task']} | {r['algo']} | {r['reward']} | {r['runs']} | {r['multiple']:.2g} | {r['steps']} "
                    f"| {r['train_s']:.0f} | {r['success']:.0%} | {r['unsafe']:.0%} | {r['mean_rho']:+.3f} | "
                    + (f"{sh['success']:.0%} | {sh['unsafe']:.0%} |" if sh else "- | - |"))
    return "\n".join(rows)


def minutes(items: list[str]) -> dict[str, float]:
    return {k: float(v) for k, v in (item.split("=") for item in items)}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--tasks", nargs="+", default=list(TASKS), choices=list(TASKS))
    ap.add_argument("--algos", nargs="+", default=["ppo", "sac"], choices=["ppo", "sac"])
    ap.add_argument("--rewards", nargs="+", default=["terminal", "dense"], choices=["terminal", "dense"])
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--multiples", nargs="+", type=float, default=[0.5, 1, 2, 5, 10, 20])
    ap.add_argument("--max-minutes", nargs="+", default=["ppo=9", "sac=4.5"], help="training wall per agent, ALGO=MIN")
    ap.add_argument("--episodes", type=int, default=100, help="evaluation starts (stlctl: 100)")
    ap.add_argument("--shield", nargs="*", default=[], help="TASK=RUN: also evaluate through RUN's CBF filter")
    ap.add_argument("--shield-at", nargs="*", type=float, default=[1.0], help="multiples evaluated through the "
                    "shield (besides the last checkpoint)")
    ap.add_argument("--quick", action="store_true", help="unicycle, dense, 0.1x and 0.5x budget, 20 starts, 1 min each")
    ap.add_argument("--out", type=Path, default=None, help="write the records as JSON")
    a = ap.parse_args()
    if a.quick:
        a.tasks, a.rewards, a.multiples, a.episodes = ["unicycle"], ["dense"], [0.1, 0.5], 20
        a.max_minutes = ["ppo=1", "sac=1"]
    torch.set_num_threads(1)
    caps, shields = minutes(a.max_minutes), dict(s.split("=", 1) for s in a.shield)
    load0, t0, records = os.getloadavg(), time.perf_counter(), []
    for name in a.tasks:
        task = load_task(name, a.seed)
        print(f"# {name}: stlctl budget {task.budget} system runs, evaluation seed {task.eval_seed}", flush=True)
        for algo in a.algos:
            for reward in a.rewards:
                records += train_and_evaluate(task, algo, reward, a.multiples, caps.get(algo, 10.0), a.episodes,
                                              shields.get(name), tuple(a.shield_at))
    import stable_baselines3

    meta = {"sb3": stable_baselines3.__version__, "torch": torch.__version__, "seed": a.seed, "episodes": a.episodes,
            "wall_s": round(time.perf_counter() - t0, 1), "load_before": load0, "load_after": os.getloadavg(),
            "max_minutes": caps}
    print(table(records))
    print(f"wall {meta['wall_s']:.0f} s; load average before {load0[0]:.2f}, after {meta['load_after'][0]:.2f}")
    if a.out:
        a.out.parent.mkdir(parents=True, exist_ok=True)
        a.out.write_text(json.dumps({"meta": meta, "records": records}, indent=1) + "\n")


if __name__ == "__main__":
    main()
