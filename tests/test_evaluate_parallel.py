"""Evaluation in worker processes: the same numbers for any worker count, and a worker's failure
surfaces in the parent (no hang, no leftover processes)."""

from __future__ import annotations

import multiprocessing as mp
import os
from pathlib import Path

import numpy as np
import pytest
import torch

from stlctl.errors import UserError
from stlctl.learn.model import DynamicsModel
from stlctl.loop.config import from_dict, resolve, to_dict
from stlctl.loop.controller import SafeController
from stlctl.loop.episode import Exploration, run_episode
from stlctl.loop.evaluate import evaluate
from stlctl.loop.parallel import EvaluationUserError, EvaluationWorkerError, worker_count
from stlctl.loop.seeds import episode_seeds
from stlctl.robots.descriptor import load_robot
from stlctl.robots.user_system import UserSystemError
from stlctl.safety import CBFConfig, CBFFilter
from stlctl.settings import parse_sets
from stlctl.spec import load_spec

torch.set_num_threads(1)
ROOT = Path(__file__).resolve().parents[1]
EPISODES = 6


@pytest.fixture(scope="module")
def setup():
    """The unicycle's reach-avoid task and a dropout model normalised on a few random runs (untrained:
    the filter only needs a covariance that varies with the masks)."""
    robot = load_robot("unicycle")
    spec = load_spec(ROOT / "specs" / "reach_avoid.stl", robot)
    system = robot.make_system()
    rng = np.random.default_rng(0)
    eps = [run_episode(system, system.sample_initial_state(rng), 10, SafeController(Exploration(robot, rng)))
           for _ in range(3)]
    system.close()
    X = torch.as_tensor(np.concatenate([e.states[:-1] for e in eps]), dtype=torch.float32)
    U = torch.as_tensor(np.concatenate([e.controls for e in eps]), dtype=torch.float32)
    Xn = torch.as_tensor(np.concatenate([e.states[1:] for e in eps]), dtype=torch.float32)
    torch.manual_seed(0)
    model = DynamicsModel(robot.n_state, robot.n_control, (32, 32), 0.2, robot.sincos_pairs)
    model.set_normalisation(X, U, Xn)
    return robot, spec, model.eval()


def run(setup, workers: int, make_filter=None) -> dict:
    robot, spec, model = setup

    def calibrated_filter() -> CBFFilter:  # as the loop's cycle_filter with a calibration (per-row lambdas)
        filt = CBFFilter.from_model(spec.barriers, robot, model, CBFConfig(n_z=10))
        filt.set_row_lambdas(np.full(filt.R, 6.0))
        return filt

    def agent(mode: str) -> SafeController:  # exploration noise through the filter: a controller with noise
        return SafeController(Exploration(robot, np.random.default_rng(0), 1.0, 0.5),
                              (make_filter or calibrated_filter)() if mode == "cbf" else None)

    ticks = []
    res = evaluate(spec, robot, agent, EPISODES, seed=11, progress=ticks.append, workers=workers)
    assert sum(ticks) == 2 * EPISODES
    return res


def test_worker_count_does_not_change_the_numbers(setup) -> None:
    one, two = run(setup, 1), run(setup, 2)
    for mode in ("cbf", "no_cbf"):
        for key, value in one.stats[mode].as_dict().items():
            if not key.endswith(("_ms_median", "_ms_p99")):  # wall-clock times differ
                assert two.stats[mode].as_dict()[key] == value, (mode, key)
        for a, b in zip(one.episodes[mode], two.episodes[mode], strict=True):
            np.testing.assert_array_equal(a.states, b.states)
            np.testing.assert_array_equal(a.controls, b.controls)
            assert a.estop_step == b.estop_step and len(a.filter_infos) == len(b.filter_infos)
            for ia, ib in zip(a.filter_infos, b.filter_infos, strict=True):
                for key, value in ia.items():
                    if not key.endswith("_ms"):
                        np.testing.assert_array_equal(ib[key], value, err_msg=key)
    # the masks mattered (sigma > 0 where rows were active) and the filter changed some runs
    sig = np.concatenate([np.nan_to_num(i["sigma"]) for e in one.episodes["cbf"] for i in e.filter_infos])
    assert sig.max() > 0
    assert any(i["modified"] for e in one.episodes["cbf"] for i in e.filter_infos)
    assert not mp.active_children()


def test_an_episode_depends_on_its_seed_only() -> None:
    a = episode_seeds(3, 4, "cbf")
    assert a == episode_seeds(3, 4, "cbf") and len(set(a)) == 2
    assert a != episode_seeds(3, 5, "cbf") and a != episode_seeds(3, 4, "no_cbf") and a != episode_seeds(4, 4, "cbf")


class Boom:
    def __init__(self, how: str) -> None:
        self.how = how

    def certify(self, x: np.ndarray, u: np.ndarray, t: int) -> tuple[np.ndarray, dict]:
        if t == 3:
            if self.how == "die":
                os._exit(3)  # a worker killed without a word (segfault, OOM killer)
            if self.how == "user":  # as a user's system that returns NaN in a worker
                raise UserSystemError("system mine:Arm: step returned a non-finite state [nan, 0.0]")
            raise ValueError("boom in the filter")
        return u, {}


@pytest.mark.parametrize("how,match", [("raise", "boom in the filter"), ("die", "without reporting")])
def test_a_failing_worker_raises_in_the_parent(setup, how: str, match: str) -> None:
    with pytest.raises(EvaluationWorkerError, match=match):
        run(setup, 2, make_filter=lambda: Boom(how))
    assert not mp.active_children()


def test_a_user_error_in_a_worker_stays_a_user_error(setup) -> None:
    """It was an EvaluationWorkerError with the worker's traceback: a bug report (exit 70) for what
    is one error line (exit 1) when the same episode runs in this process."""
    with pytest.raises(EvaluationUserError) as info:
        run(setup, 2, make_filter=lambda: Boom("user"))
    assert isinstance(info.value, UserError) and "Traceback" not in str(info.value)
    assert str(info.value) == "system mine:Arm: step returned a non-finite state [nan, 0.0]"
    assert not mp.active_children()


def test_eval_workers_setting() -> None:
    assert resolve(None).eval_workers == 0
    cfg = resolve(parse_sets(["eval_workers=2"]))
    assert cfg.eval_workers == 2 and from_dict(to_dict(cfg)).eval_workers == 2
    for bad in ("two", -1):
        with pytest.raises(ValueError, match="eval_workers"):
            resolve({"eval_workers": bad})
    assert 1 <= worker_count(0, 100) <= min(len(os.sched_getaffinity(0)), 4)
    assert worker_count(0, 1) == 1 and worker_count(8, 3) == 3 and worker_count(1, 50) == 1
    with pytest.raises(ValueError, match=">= 0"):
        worker_count(-1, 10)
