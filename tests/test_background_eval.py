"""Cycle k's evaluation beside cycle k + 1's training (``eval_overlap``, issue 14 section 3).

The claim is "the same numbers, less wall time": every cycle's ``eval.json`` (timings aside),
every model and policy, and the data are identical with the overlap on and off; an interruption
while an evaluation runs in the background leaves that evaluation to do, with no process left
behind, and the resumed run reproduces the uninterrupted one; an error in the background is the
same one-line user error it would be in the foreground.
"""

from __future__ import annotations

import json
import multiprocessing as mp
from pathlib import Path
from typing import Any

import pytest
from test_regression_fixture import _numbers, data_sha256, weights_sha256

import stlctl.loop.background as background
import stlctl.loop.plan as plan
from stlctl.api.training import new_run, open_run, train
from stlctl.loop.background import BackgroundEvalError
from stlctl.loop.parallel import can_fork, usable_cpus
from stlctl.runs import RunDirError

SPEC = Path(__file__).resolve().parents[1] / "specs" / "reach_avoid.stl"
CYCLES = 2
TINY = {"n_init_runs": 6, "runs_per_cycle": 2, "eval_episodes": 4, "cycles": CYCLES,
        "model": {"max_epochs": 5, "hidden": [16, 16]}, "policy": {"layers": 1, "width": 8},
        "improve": {"n_rollouts": 8, "max_iterations": 4, "min_iterations": 1, "val_size": 4, "val_every": 2}}

needs_two_cores = pytest.mark.skipif(usable_cpus() < 2 or not can_fork(), reason="overlap needs 2 cores and fork")


def run(path: Path, overlap: bool) -> Path:
    train(new_run(SPEC, "unicycle", path, {**TINY, "eval_overlap": overlap}))
    return path


def numbers(path: Path) -> dict[str, Any]:
    out: dict[str, Any] = {"data": data_sha256(path)}
    for k in range(1, CYCLES + 1):
        d = path / "cycles" / f"{k:03d}"
        out[k] = (_numbers(json.loads((d / "eval.json").read_text())),
                  weights_sha256(d / "model.pt"), weights_sha256(d / "policy.pt"))
    return out


def eval_steps(path: Path) -> dict[int, dict[str, Any]]:
    lines = [json.loads(x) for x in (path / "metrics.jsonl").read_text().splitlines()]
    return {m["cycle"]: m for m in lines if m["event"] == "step" and m["step"] == "eval"}


@pytest.fixture(scope="module")
def reference(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return numbers(run(tmp_path_factory.mktemp("fg") / "run", overlap=False))


@needs_two_cores
def test_overlap_gives_the_same_numbers(tmp_path: Path, reference: dict[str, Any]) -> None:
    path = run(tmp_path / "run", overlap=True)
    assert numbers(path) == reference
    steps = eval_steps(path)
    assert sorted(steps) == [1, 2]
    assert "overlapped" in steps[1]  # beside cycle 2's training
    assert "overlapped" not in steps[2]  # the last in the foreground
    evals = [json.loads(x) for x in (path / "metrics.jsonl").read_text().splitlines()]
    assert [m["cycle"] for m in evals if m["event"] == "eval"] == [1, 2]  # logged once each, in order
    assert "beside training" in (path / "report.md").read_text()


@needs_two_cores
def test_interrupted_while_evaluating_behind_resumes_to_the_same_numbers(
        tmp_path: Path, reference: dict[str, Any], monkeypatch: pytest.MonkeyPatch) -> None:
    real = plan.improve_policy_step

    def interrupted(ctx: Any, k: int) -> Any:
        if k == 2:  # cycle 1's evaluation is running in the background now
            raise KeyboardInterrupt
        return real(ctx, k)

    monkeypatch.setattr(plan, "improve_policy_step", interrupted)
    path = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        run(path, overlap=True)
    assert not mp.active_children()  # the background evaluation was stopped, not orphaned
    done = json.loads((path / "state.json").read_text())["done"]
    assert "model:2" in done and "eval:1" not in done and "policy:2" not in done
    monkeypatch.setattr(plan, "improve_policy_step", real)
    train(open_run(path))
    assert numbers(path) == reference


@needs_two_cores
def test_a_user_error_behind_is_a_user_error(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(ctx: Any, k: int, log: bool = True) -> Any:
        raise RunDirError(f"cycles/{k:03d}/eval.json: no space left on device")

    monkeypatch.setattr(background, "eval_step", broken)  # the forked child runs this copy
    path = tmp_path / "run"
    with pytest.raises(BackgroundEvalError, match="cycle 1's evaluation: .*no space left"):
        run(path, overlap=True)
    assert not mp.active_children()
    done = json.loads((path / "state.json").read_text())["done"]
    assert "eval:1" not in done and "policy:2" in done  # training went on; the evaluation stays to do


def test_a_sweep_trial_keeps_to_its_one_core(tmp_path: Path) -> None:
    """A sweep runs one trial per core: no background evaluation unless the sweep's settings ask."""
    from stlctl.api.sweep import run_trial
    from stlctl.loop.sweep import Trial

    res = run_trial(str(tmp_path), Trial("t", str(SPEC), 0), "unicycle", {**TINY, "eval_workers": 1})
    assert res["status"] == "done", res
    steps = eval_steps(tmp_path / "t")
    assert sorted(steps) == [1, 2] and not any("overlapped" in m for m in steps.values())
