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
# 4.2 kHz physics: PyBullet applies joint damping explicitly, stable only for h < 2*I/d = 0.32 ms on the
# 7.9e-5 kg*m^2 flange (joint6); at 50 substeps (h = 3.3 ms) joint6 spun to +-100 rad/s while training.
# More substeps rather than less damping: the torque boxes stay sized for 0.5 (about 2 rad/s per N*m).
substeps: 700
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
    assert "damping" not in checked.stderr  # the fixed descriptor is stable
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


UNSTABLE = XARM.replace("substeps: 700", "substeps: 50")  # the test's old values, which QA saw blow up


def test_joint_damping_too_stiff_for_the_substep_warns_with_the_fix(tmp_path):
    from stlctl.robots.descriptor import load_robot
    from stlctl.robots.urdf_stability import damping_warnings

    (tmp_path / "old.yaml").write_text(UNSTABLE)
    (tmp_path / "new.yaml").write_text(XARM)
    old = damping_warnings(load_robot(tmp_path / "old.yaml"))
    assert len(old) == 1, old  # only the flange: joint5's d*h/I is 0.4, far from 2
    text = old[0]
    assert text.startswith(f"{tmp_path / 'old.yaml'}: joint joint6: damping 0.5 ")
    assert "7.91e-05 kg*m^2" in text and "h = dt / substeps = 3.33 ms" in text and "2*I/d = 0.317 ms" in text
    assert "substeps: 659 or more" in text and "joint_damping: 0.037 or less" in text
    assert damping_warnings(load_robot(tmp_path / "new.yaml")) == []
    (tmp_path / "vel.yaml").write_text(UNSTABLE.replace("control: torque", "control: velocity"))
    assert damping_warnings(load_robot(tmp_path / "vel.yaml")) == []  # velocity motors hold it
    # each suggested fix really is quiet
    for fix in ("substeps: 659", "joint_damping: 0.037"):
        key = fix.split(":")[0]
        fixed = tmp_path / f"{key}.yaml"
        lines = [fix if line.startswith(f"{key}:") else line for line in UNSTABLE.splitlines()]
        fixed.write_text("\n".join(lines) + "\n")
        assert damping_warnings(load_robot(fixed)) == [], fix


def test_shipped_arms_and_other_systems_have_no_damping_warning():
    from stlctl.robots.descriptor import load_robot
    from stlctl.robots.urdf_stability import damping_warnings

    for name in ("iiwa", "panda", "baxter", "point_mass", "unicycle", "firefighting"):
        assert damping_warnings(load_robot(name)) == [], name


def test_check_and_train_print_the_damping_warning(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from stlctl.api import training
    from stlctl.cli import app

    (tmp_path / "old.yaml").write_text(UNSTABLE)
    (tmp_path / "new.yaml").write_text(XARM)
    (tmp_path / "reach.stl").write_text(SPEC)
    runner = CliRunner()
    line = f"warning: {tmp_path / 'old.yaml'}: joint joint6: damping 0.5"
    checked = runner.invoke(app, ["check", str(tmp_path / "reach.stl"), "--robot", str(tmp_path / "old.yaml")])
    assert checked.exit_code == 0, checked.output
    assert line in checked.stderr and line not in checked.stdout
    doc = json.loads(runner.invoke(app, ["check", str(tmp_path / "reach.stl"), "--robot", str(tmp_path / "old.yaml"),
                                         "--json"]).stdout)
    assert len(doc["warnings"]) == 1 and doc["warnings"][0].startswith(line.removeprefix("warning: "))
    assert doc["start_violations"] == [] and "barriers" in doc  # the existing keys stay
    doc = json.loads(runner.invoke(app, ["check", str(tmp_path / "reach.stl"), "--robot", str(tmp_path / "new.yaml"),
                                         "--json"]).stdout)
    assert doc["warnings"] == []

    def stop(*args, **kwargs):  # the run has started (and warned): stop before any physics
        raise KeyboardInterrupt

    monkeypatch.setattr(training, "train", stop)
    trained = runner.invoke(app, ["train", str(tmp_path / "reach.stl"), "--robot", str(tmp_path / "old.yaml"),
                                  "--run", str(tmp_path / "run")])
    assert trained.exit_code == 130, trained.output
    assert trained.stderr.count("warning: ") == 1 and line in trained.stderr
