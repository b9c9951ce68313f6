"""A built-in system whose descriptor asks more than it can integrate (a huge dt, control box or
initial speed) returns NaN states. `stlctl train` wrote them to the run's first data file and then
blamed the file ("holds NaN or inf values; remove the file (or the run) and resume", which diverged
again); it now stops at the first such state with one line naming the descriptor (exit 1)."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from stlctl.cli import app

TINY = [x for kv in ("n_init_runs=2", "runs_per_cycle=1", "eval_episodes=2", "eval_workers=1",
                     "improve.max_iterations=2") for x in ("--set", kv)]

POINT_MASS = {  # dt = 1e100 s: the first step's position overflows to inf
    "name": "pm_huge", "system": "point_mass", "dt": 1e100, "state": ["px", "py", "vx", "vy"],
    "controls": {"ax": {"low": -1e250, "high": 1e250}, "ay": {"low": -1e250, "high": 1e250}},
    "init": {"low": [0, 0, 0, 0], "high": [1, 1, 0, 0]}, "signals": {"p": {"state": ["px", "py"]}},
}
ARM = {  # joint speeds of 1e300 rad/s at the start: PyBullet's next state is NaN
    "name": "arm_fast", "system": "urdf", "urdf": "pybullet_data:TwoJointRobot_w_fixedJoints.urdf",
    "dt": 0.1, "substeps": 20, "state": ["q1", "q2", "dq1", "dq2"],
    "controls": {"u1": {"low": -1, "high": 1}, "u2": {"low": -1, "high": 1}},
    "init": {"low": [0, 0, -1e300, 0], "high": [0, 0, 1e300, 0]},
    "signals": {"p": {"map": "link_position", "link": "link_2"}},
}


@pytest.mark.parametrize("robot", [POINT_MASS, ARM], ids=["point_mass", "urdf"])
def test_a_diverging_simulation_names_the_descriptor(tmp_path: Path, robot: dict) -> None:
    descriptor = tmp_path / "robot.yaml"
    descriptor.write_text(yaml.safe_dump(robot))
    spec = tmp_path / "s.stl"
    spec.write_text("task = F[0, 3] (p.x >= 100)\nsafety = G[0, 3] (p.y >= -1000)\n")
    run = tmp_path / "run"
    r = CliRunner().invoke(app, ["train", str(spec), "--robot", str(descriptor), "--run", str(run), "--cycles", "1",
                                 *TINY])
    assert r.exit_code == 1, r.output
    assert "Traceback" not in r.output
    errors = [line for line in r.output.splitlines() if line.startswith("error:")]
    assert len(errors) == 1, r.output
    assert f"{descriptor}: robot {robot['name']}: the simulation reached a non-finite state" in errors[0]
    assert "dt, substeps, controls or init" in errors[0]
    assert not list((run / "data").glob("*.npz"))  # nothing was recorded that a resume would trust


def test_the_gym_bridge_raises_instead_of_returning_a_nan_observation(tmp_path: Path) -> None:
    """stlctl.gym handed the diverged state to the agent as an observation (inf, then NaN rewards)."""
    from stlctl import gym as stlgym
    from stlctl.errors import UserError

    descriptor = tmp_path / "robot.yaml"
    descriptor.write_text(yaml.safe_dump(POINT_MASS))
    import numpy as np

    env = stlgym.make("task = F[0, 3] (p.x >= 100)\nsafety = G[0, 3] (p.y >= -1000)\n", descriptor, dtype=np.float64)
    env.reset(seed=0)
    with pytest.raises(UserError, match="the simulation reached a non-finite state"):
        env.step(np.array([1e250, 1e250]))  # 1e250 m/s^2 for 1e100 s: the position overflows
