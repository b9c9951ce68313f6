"""What a run of a user's robot writes and says: episode CSVs (``eval --out``) of a robot with a clock
state and signal named ``t``, the robot's name in a run of a descriptor without ``name:``, and an
evaluation worker ended by the user's code."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import stlctl
from stlctl.api.results import _columns, _csv
from stlctl.cli.app import app
from stlctl.robots import system as system_mod
from stlctl.robots.descriptor import load_robot

CLOCK = """
import numpy as np

class Clock:
    def __init__(self, robot):
        self.dt = robot.dt
    def reset(self, x0):
        self.x = np.array(x0, dtype=float)
    def step(self, u):
        self.x = self.x + self.dt * np.array([1.0, u[0]])
        return self.x
"""
DESCRIPTOR = """
system: "qa_clock_sys:Clock"
dt: 0.1
state: [t, x]
controls:
  u: {low: -1, high: 1}
init: {low: [0, -0.2], high: [0, 0.2]}
signals:
  x: {state: [x]}
  t: {state: [t]}
"""
SPEC = "task = F[0, 1s] (x >= 0.3)\nsafety = G[0, 1.5s] (x <= 1.5)\n"


@pytest.fixture()
def clock(tmp_path: Path):
    saved = system_mod.systems()
    (tmp_path / "qa_clock_sys.py").write_text(CLOCK)
    (tmp_path / "clock.yaml").write_text(DESCRIPTOR)
    (tmp_path / "clock.stl").write_text(SPEC)
    yield tmp_path
    system_mod._SYSTEMS.clear()
    system_mod._SYSTEMS.update(saved)
    sys.modules.pop("qa_clock_sys", None)


def test_an_episode_csv_of_a_robot_with_a_signal_named_t_reads_back(clock: Path) -> None:
    """The header was "t,x,t" (the time stamps, then the clock signal): monitor refused the file
    ("duplicate column name 't'"), though the spec never reads t."""
    robot = load_robot(clock / "clock.yaml")
    spec = stlctl.load_spec(clock / "clock.stl", robot=clock / "clock.yaml")
    states = np.stack([np.arange(16) * 0.1, np.linspace(0.0, 0.6, 16)], axis=1)
    names, values = _columns(robot, states)
    assert names == ["t", "x"]
    (clock / "ep.csv").write_text(_csv(names, values))
    r = CliRunner().invoke(app, ["monitor", str(clock / "clock.stl"), str(clock / "ep.csv"), "--json"])
    assert r.exit_code == 0, r.output
    import json

    assert json.loads(r.output)[0]["robustness"] == pytest.approx(float(spec.robustness(states)))


def test_a_run_keeps_the_name_of_a_descriptor_without_one(clock: Path) -> None:
    """The run's copy is robot.yaml, and a descriptor without ``name:`` is named after its file: the run's
    robot was "robot" (episodes.json, exported controller.json, report titles after --resume)."""
    from stlctl.api.training import new_run
    from stlctl.loop.context import RunContext

    ctx = new_run(clock / "clock.stl", clock / "clock.yaml", clock / "run")
    assert ctx.robot.name == "clock"
    assert RunContext.open(clock / "run").robot.name == "clock"
    assert stlctl.load_robot(clock / "run" / "robot.yaml").n_state == 2
    named = clock / "named.yaml"
    named.write_text("name: my_clock\n" + DESCRIPTOR)
    new_run(clock / "clock.stl", named, clock / "run2")
    assert (clock / "run2" / "robot.yaml").read_text() == named.read_text()  # a name: the copy is unchanged
    assert RunContext.open(clock / "run2").robot.name == "my_clock"


def test_a_worker_that_the_users_code_ends_is_the_users_error(clock: Path) -> None:
    """``os._exit`` (or a segfault in an extension) in the user's step in an evaluation worker was "a bug
    in stlctl 0.1.0 ... please report it" with stlctl's traceback (exit 70)."""
    import multiprocessing as mp

    from stlctl.loop.controller import SafeController
    from stlctl.loop.episode import Exploration
    from stlctl.loop.evaluate import evaluate
    from stlctl.loop.parallel import EvaluationUserError
    from stlctl.spec import parse_spec

    (clock / "qa_clock_sys.py").write_text(CLOCK.replace("        self.x = self.x + self.dt", (
        "        if self.x[0] > 0.35:\n            import os\n            os._exit(3)\n"
        "        self.x = self.x + self.dt")))
    robot = load_robot(clock / "clock.yaml")
    spec = parse_spec(SPEC, "<spec>", robot.signal_dims(), robot.dt)

    def agent(mode: str) -> SafeController:
        return SafeController(Exploration(robot, np.random.default_rng(0)))

    with pytest.raises(EvaluationUserError, match=r"the evaluation worker for episodes \d\.\.\d exited \(code 3\) "
                       r"without reporting while it ran system qa_clock_sys:Clock: code of that system"):
        evaluate(spec, robot, agent, 4, seed=1, workers=2)
    assert not mp.active_children()
