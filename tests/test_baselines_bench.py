"""benchmarks/baselines.py scores a policy exactly as ``stlctl eval`` would (issue 14 §4).

The SB3 agents themselves are not trained here (SB3 is a benchmark-only extra that CI does not
install): this checks the parts the comparison rests on, without SB3: stlctl's budgets, the
evaluation starts, and that the benchmark's success / unsafe / robustness on those starts equal
``stlctl.loop.evaluate.evaluate``'s for the same controls (emergency stop off, as in the env).
"""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("gymnasium")

from stlctl.loop.evaluate import evaluate  # noqa: E402
from stlctl.spec import load_spec  # noqa: E402


def _bench():
    path = Path(__file__).parents[1] / "benchmarks" / "baselines.py"
    spec = importlib.util.spec_from_file_location("bench_baselines", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules["bench_baselines"] = mod  # dataclasses look their module up
    spec.loader.exec_module(mod)
    return mod


class Constant:
    """A stlctl evaluation agent that applies one fixed control."""

    def __init__(self, u: np.ndarray) -> None:
        self.u, self.last_info = u, {}

    def reset(self) -> None:
        pass

    def act(self, x: np.ndarray) -> np.ndarray:
        return self.u


def test_budgets_are_the_descriptors_whole_runs():
    bench = _bench()
    assert bench.load_task("unicycle", 0).budget == 180  # defaults: 100 + 20 * (5 - 1)
    assert bench.load_task("firefighting", 0).budget == 110  # paper's fleet column: 50 + 20 * (4 - 1)
    assert bench.load_task("firefighting", 1).eval_seed != bench.load_task("firefighting", 0).eval_seed


def test_evaluation_matches_stlctl_eval_on_the_same_starts():
    bench = _bench()
    task = bench.load_task("unicycle", 0)
    spec = load_spec(task.spec, task.robot)
    n, seed = 8, task.eval_seed
    x0s = bench.evaluation_x0s(task.robot, seed, n)
    assert len({tuple(x) for x in x0s}) == n
    # Straight ahead at a quarter of full speed: 1.9 m, into the obstacle from some of these starts.
    u = np.array([0.1875, 0.0])  # [-0.5, 0] in the agent's [-1, 1] box: exact in float32
    ref = evaluate(spec, task.robot, lambda mode: Constant(u), n, seed, modes=("no_cbf",), emergency_stop=False)
    got_x0 = np.stack([ep.states[0] for ep in ref.episodes["no_cbf"]])
    env = bench.make_env(task, "terminal")
    try:
        first = np.stack([env.reset(options={"x0": x0})[0][:-1] for x0 in x0s])
        np.testing.assert_allclose(first, got_x0, atol=1e-6)  # the env's observation is float32
        stats = bench.rollout_stats(env, lambda obs: np.array([-0.5, 0.0], np.float32), x0s)
    finally:
        env.close()
    want = ref.stats["no_cbf"]
    assert 0 < want.unsafe_rate < 1
    assert stats["success"] == want.success_rate
    assert stats["unsafe"] == want.unsafe_rate
    assert stats["mean_rho"] == pytest.approx(want.mean_robustness, abs=1e-9)
