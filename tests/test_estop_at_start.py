"""A spec whose safety is violated at every initial state: each collected run's emergency stop fires at
t = 0, so no run has a transition. `stlctl train` said "RUN holds no transitions yet; run the initial
collection first", right after that collection; it says why now."""

from __future__ import annotations

import yaml
from typer.testing import CliRunner

from stlctl.cli import app

ROBOT = {
    "system": "point_mass", "dt": 0.25, "state": ["px", "py", "vx", "vy"],
    "controls": {"ax": {"low": -1.0, "high": 1.0}, "ay": {"low": -1.0, "high": 1.0}},
    "init": {"low": [0, 0, 0, 0], "high": [1, 1, 0, 0]}, "signals": {"p": {"state": ["px", "py"]}},
}


def test_every_run_stopped_at_the_start_says_so(tmp_path):
    robot = tmp_path / "pm.yaml"
    robot.write_text(yaml.safe_dump(ROBOT))
    spec = tmp_path / "s.stl"
    spec.write_text("task = F[0, 4] (p.x >= 0.5)\nsafety = G[0, 4] (p.x >= 100)\n")
    r = CliRunner().invoke(app, ["train", str(spec), "--robot", str(robot), "--run", str(tmp_path / "run"),
                                 "--cycles", "1", "--set", "n_init_runs=3"])
    assert r.exit_code == 1, r.output
    assert "every one of the 3 system runs in" in r.output and "stopped at t = 0" in r.output, r.output
    assert "run the initial collection first" not in r.output
