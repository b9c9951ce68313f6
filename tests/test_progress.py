"""Training you can follow: plain progress lines without a terminal, TensorBoard curves."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from test_scripting import TINY, run


def test_plain_progress_lines_at_most_every_ten_seconds() -> None:
    import io

    from stlctl.cli.plain_progress import PlainProgress

    now = [0.0]
    buf = io.StringIO()
    p = PlainProgress(buf, every=10.0, clock=lambda: now[0])
    tick = p.task("cycle 1: model", 100)
    for i in range(60):                                         # one step a second for a minute
        now[0] += 1.0
        tick(1, f"loss {1.0 / (i + 1):.3g}")
    tick2 = p.task("cycle 1: policy", 10)                       # the model stopped early at 60/100
    tick2(10)
    out = buf.getvalue().splitlines()
    model_lines = [ln for ln in out if "model" in ln]
    assert model_lines[0].endswith("cycle 1: model: start (100 steps)")
    assert 5 <= len([ln for ln in model_lines if ": start" not in ln and ": done" not in ln]) <= 6
    assert model_lines[-1].endswith("cycle 1: model: done 60/100 (loss 0.0167)")
    assert out[-1].endswith("cycle 1: policy: done 10/10") and out[-1].startswith("[  1:00]")


def test_a_phase_an_error_ends_is_stopped_not_done(tmp_path: Path) -> None:
    """A user's system that fails in its second run: the log said "initial data ...: done 1/8" above the
    error, as if the phase had finished."""
    (tmp_path / "qa_progress_failing.py").write_text(
        "import numpy as np\n"
        "class Failing:\n"
        "    calls = 0\n"
        "    def __init__(self, robot): pass\n"
        "    def reset(self, x0): self.x = np.array(x0, dtype=float)\n"
        "    def step(self, u):\n"
        "        Failing.calls += 1\n"
        "        if Failing.calls > 30: raise RuntimeError('motor fault')\n"
        "        self.x = self.x + 0.1 * u\n"
        "        return self.x\n")
    (tmp_path / "failing.yaml").write_text(
        'system: "qa_progress_failing:Failing"\ndt: 0.1\nstate: [x]\ncontrols:\n  u: {low: -1, high: 1}\n'
        "init: {low: [0], high: [0]}\nsignals:\n  x: {state: [x]}\n")
    (tmp_path / "spec.stl").write_text("task = F[0, 20] (x >= 0.5)\n")
    r = run("train", tmp_path / "spec.stl", "--robot", tmp_path / "failing.yaml", "--run", tmp_path / "run",
            "--cycles", "1", *TINY)
    assert r.exit_code == 1 and "motor fault" in r.output, r.output
    lines = [ln for ln in r.output.splitlines() if "initial data" in ln]
    assert lines[-1].endswith("initial data (random controls): stopped 1/8"), r.output
    assert not [ln for ln in lines if ": done" in ln]


def test_tensorboard_gets_the_same_curves(tmp_path: Path) -> None:
    pytest.importorskip("tensorboard")
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    run_dir = tmp_path / "tb_run"
    r = run("train", "point_mass_reach", "--robot", "point_mass", "--run", run_dir, "--cycles", "1", "--seed", "2",
            "--tensorboard", *TINY)
    assert r.exit_code == 0, r.output
    acc = EventAccumulator(str(run_dir / "tensorboard"))
    acc.Reload()
    tags = set(acc.Tags()["scalars"])
    assert {"cycle1/model/train_loss", "cycle1/model/val_loss", "cycle1/policy/objective",
            "eval/cbf/success_rate", "eval/no_cbf/unsafe_rate"} <= tags
    events = [json.loads(ln) for ln in (run_dir / "metrics.jsonl").read_text().splitlines()]
    model = next(e for e in events if e["event"] == "model_curve")
    tb_loss = [s.value for s in acc.Scalars("cycle1/model/train_loss")]
    assert tb_loss == pytest.approx(model["train_loss"], rel=1e-6)   # float32 in the event file
