"""A user's own arm without code changes: a descriptor and a spec for pybullet_data's xArm6, written
in a temporary directory, check and train (1 cycle, tiny settings) through the CLI."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

XARM = """\
name: xarm6
description: UFactory xArm6 from pybullet_data, torques on top of gravity compensation.
system: urdf
urdf: pybullet_data:xarm/xarm6_robot.urdf
joints: [joint1, joint2, joint3, joint4, joint5, joint6]
control: torque
joint_damping: 0.5
dt: "1/6"
substeps: 50
base: {position: [0, 0, 0], rpy: [0, 0, 0]}
state: [q1, q2, q3, q4, q5, q6, dq1, dq2, dq3, dq4, dq5, dq6]
controls:
  tau1: {low: -3, high: 3}
  tau2: {low: -3, high: 3}
  tau3: {low: -3, high: 3}
  tau4: {low: -1, high: 1}
  tau5: {low: -1, high: 1}
  tau6: {low: -1, high: 1}
init:
  low:  [-0.05, -0.35, -0.65, -0.05, 0.85, -0.05, 0, 0, 0, 0, 0, 0]
  high: [ 0.05, -0.25, -0.55,  0.05, 0.95,  0.05, 0, 0, 0, 0, 0, 0]
signals:
  p:    {map: link_position, link: link6}
  tilt: {map: link_tilt, link: link6, axis: [0, 0, 1]}
scene:
  boxes: [{name: table, center: [0.4, 0, -0.02], size: [0.8, 0.8, 0.04]}]
  balls: [{name: obs, center: [0.45, 0.15, 0.1], radius: 0.06}]
"""

SPEC = """\
# Tool point of the xArm6 (start near (0.36, 0, 0.31)) into a box below, tool pointing down.
region goal = box([0.30, -0.08, 0.15], [0.45, 0.08, 0.30])
region obs  = ball([0.45, 0.15, 0.1], 0.06)
task   = F[0, 1s] G[0, 0.5s] (p in goal) and G[0, 1.5s] (tilt <= 40deg)
safety = G[0, 1.5s] (p.z >= 0.0) and G[0, 1.5s] (p not in obs)
"""

TINY = ["n_init_runs=6", "runs_per_cycle=2", "eval_episodes=3", "run_steps=9", "model.max_epochs=5",
        "model.min_val=2", "improve.n_rollouts=8", "improve.max_iterations=4", "improve.min_iterations=1",
        "improve.val_size=8", "improve.val_every=2"]


def _stlctl(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    cmd = [sys.executable, "-m", "stlctl", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=600,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})


@pytest.mark.slow
def test_xarm_descriptor_checks_and_trains(tmp_path):
    (tmp_path / "xarm6.yaml").write_text(XARM)
    (tmp_path / "reach.stl").write_text(SPEC)
    checked = _stlctl("check", "reach.stl", "--robot", "xarm6.yaml", cwd=tmp_path)
    assert checked.returncode == 0, checked.stderr
    assert "p not in obs" in checked.stdout and "convex quadratic" in checked.stdout
    shown = _stlctl("robots", "show", "xarm6.yaml", "--spec", "reach.stl", "--out", "x.png", "--width", "64",
                    "--height", "48", cwd=tmp_path)
    assert shown.returncode == 0, shown.stderr
    assert (tmp_path / "x.png").read_bytes()[:4] == b"\x89PNG"
    sets = [arg for s in TINY for arg in ("--set", s)]
    trained = _stlctl("train", "reach.stl", "--robot", "xarm6.yaml", "--cycles", "1", "--seed", "1",
                      "--run", "run", *sets, cwd=tmp_path)
    assert trained.returncode == 0, trained.stdout[-2000:] + trained.stderr[-3000:]
    done = json.loads((tmp_path / "run" / "state.json").read_text())["done"]
    assert "eval:1" in done, done  # the one cycle ran to its evaluation


def test_a_relative_urdf_still_resolves_from_the_run_directory(tmp_path):
    # The run keeps a copy of the descriptor in its own folder; a urdf: path relative to the user's
    # YAML must still find the file from there (resume, eval, Controller.load).
    import shutil

    import pybullet_data

    from stlctl.robots.descriptor import load_robot
    from stlctl.runlock import release
    from stlctl.runs import RunDir

    arms = tmp_path / "user" / "arms"
    shutil.copytree(Path(pybullet_data.getDataPath()) / "xarm", arms / "xarm")
    yaml_path = tmp_path / "user" / "xarm6.yaml"
    yaml_path.write_text(XARM.replace("pybullet_data:xarm/xarm6_robot.urdf", "arms/xarm/xarm6_robot.urdf"))
    (tmp_path / "user" / "reach.stl").write_text(SPEC)
    run = RunDir.create(tmp_path / "runs" / "r", {"seed": 0}, tmp_path / "user" / "reach.stl", yaml_path)
    release(run.path)
    copied = load_robot(run.path / "robot.yaml")
    assert copied.n_state == 12 and set(copied.signals) == {"p", "tilt"}
    assert "# " not in XARM.split("urdf:")[1].split("\n")[0]  # the line had no comment to keep
    assert str(arms / "xarm" / "xarm6_robot.urdf") in (run.path / "robot.yaml").read_text()
