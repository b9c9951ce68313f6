"""``system: urdf`` on URDF files as other tools write them: what PyBullet loads, stlctl loads too,
and a file that is no URDF at all is one ``urdf:`` error naming it (qa_robots)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet_data
import pytest
import torch
import yaml

from stlctl.robots.descriptor import DescriptorError, load_robot

DATA = Path(pybullet_data.getDataPath())
INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'
ARM = f"""<robot name="a">
  <link name="base">{INERTIAL}</link>
  <link name="l1">{INERTIAL}</link>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/><origin xyz="0 0 0.5"/>
    <axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="10" velocity="1"/></joint>
</robot>
"""


def _descriptor(tmp_path: Path, urdf: str, n: int = 1, link: str = "l1") -> Path:
    d = {"system": "urdf", "urdf": urdf, "dt": 0.1, "substeps": 10,
         "state": [f"q{i}" for i in range(n)] + [f"dq{i}" for i in range(n)],
         "controls": {f"u{i}": {"low": -1, "high": 1} for i in range(n)},
         "init": {"low": [0.0] * 2 * n, "high": [0.0] * 2 * n},
         "signals": {"p": {"map": "link_position", "link": link}}}
    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump(d))
    return path


@pytest.mark.parametrize("text", ["\n\n" + '<?xml version="1.0"?>\n' + ARM, ARM + "\0", "\n  " + ARM,
                                  ARM.replace('name="a">', 'name="a" xmlns="http://www.ros.org/urdf">', 1)])
def test_files_pybullet_loads_load(tmp_path, text):
    """Blank lines before the XML declaration (pybullet_data's biped2d_pybullet.urdf), a NUL at the end
    (its humanoid.urdf), a default XML namespace: PyBullet's parser takes them; stlctl refused them."""
    (tmp_path / "a.urdf").write_bytes(text.encode())
    robot = load_robot(_descriptor(tmp_path, "a.urdf"))
    system = robot.make_system()
    try:
        system.reset(np.zeros(2))
        assert system.step(np.zeros(1)).shape == (2,)
    finally:
        system.close()


def test_biped2d_from_pybullet_data_with_the_limits_pybullet_reads(tmp_path):
    """Its ``lower="-1.57."`` is -1.57 to PyBullet (C atof); stlctl said "not a number". The torch
    kinematics and the simulated arm must agree on every limit and frame."""
    robot = load_robot(_descriptor(tmp_path, "pybullet_data:biped/biped2d_pybullet.urdf", n=9, link="l_foot"))
    system = robot.make_system()
    try:
        model = robot.extra["model"]
        ours = [(model.joint(j).lower, model.joint(j).upper) for j in robot.extra["joints"]]
        theirs = list(zip(system.q_low, system.q_high, strict=True))
        for (lo, hi), (plo, phi), j in zip(ours, theirs, robot.extra["joints"], strict=True):
            if plo <= phi:  # PyBullet's lower > upper means no limit (ours: -inf, inf)
                assert (lo, hi) == pytest.approx((plo, phi)), j
            else:
                assert (lo, hi) == (-np.inf, np.inf), j
        assert ("torso_to_rightleg", -1.57) in [(j, model.joint(j).lower) for j in robot.extra["joints"]]
        q = np.linspace(-0.3, 0.3, 9)
        system.reset(np.concatenate([q, np.zeros(9)]))
        want = system.link_pose_sim("l_foot")[0]
        got = robot.extra["kinematics"].link_pose(torch.as_tensor(q), "l_foot")[0].numpy()
        assert np.abs(want - got).max() < 1e-6
    finally:
        system.close()


@pytest.mark.parametrize("rel", ["kiva_shelf/model.sdf", "kuka_iiwa/kuka_with_gripper2.sdf"])
def test_an_sdf_file_is_named_as_not_a_urdf(tmp_path, rel):
    with pytest.raises(DescriptorError) as info:
        load_robot(_descriptor(tmp_path, f"pybullet_data:{rel}"))
    msg = str(info.value)
    assert "urdf:" in msg and rel.split("/")[-1] in msg and "<sdf>" in msg and "\n" not in msg


TINY = ["--cycles", "1", "--set", "n_init_runs=4", "--set", "runs_per_cycle=1", "--set", "eval_episodes=1",
        "--set", "model.max_epochs=3", "--set", "policy.layers=1", "--set", "policy.width=8",
        "--set", "improve.n_rollouts=8", "--set", "improve.max_iterations=1", "--set", "improve.min_iterations=1",
        "--set", "improve.val_size=8", "--set", "improve.val_every=1", "--set", "eval_overlap=false"]


@pytest.mark.parametrize("form", ["urdf:\n  a.urdf\n", "urdf: >-\n  a.urdf\n", "urdf: &file a.urdf\nname: *file\n"])
def test_a_relative_urdf_written_over_two_lines_trains(tmp_path, form, monkeypatch):
    """The run directory's copy of the descriptor makes a relative ``urdf:`` absolute by editing its line;
    with the value on the next line (or an anchor used elsewhere) the edit broke the YAML: exit 70 at
    ``stlctl train``. Train from another directory, then evaluate the run from a third."""
    from typer.testing import CliRunner

    from stlctl.cli import app

    (tmp_path / "arm").mkdir()
    (tmp_path / "arm" / "a.urdf").write_text(ARM)
    text = _descriptor(tmp_path / "arm", "a.urdf").read_text()
    desc = tmp_path / "arm" / "arm.yaml"
    desc.write_text(form + "\n".join(line for line in text.splitlines() if not line.startswith("urdf:")) + "\n")
    (tmp_path / "spec.stl").write_text("task = F[0, 5] (p.z >= -1)\nsafety = G[0, 5] (p.z >= -2)\n")
    (tmp_path / "work").mkdir()
    monkeypatch.chdir(tmp_path / "work")
    res = CliRunner().invoke(app, ["train", "../spec.stl", "--robot", "../arm/arm.yaml", "--run", "run", *TINY])
    assert res.exit_code == 0, res.output
    copy = yaml.safe_load((tmp_path / "work" / "run" / "robot.yaml").read_text())
    assert copy["urdf"] == str(tmp_path / "arm" / "a.urdf")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["eval", "work/run", "--episodes", "1", "--json"])
    assert res.exit_code == 0, res.output


def test_a_xacro_expression_says_so(tmp_path):
    """pybullet_data's husky.urdf has ``xyz="$(optenv HUSKY_IMU_XYZ 0.19 0 0.149)"``: a file for xacro."""
    with pytest.raises(DescriptorError, match=r"imu_joint.*xyz.*expand the file with xacro"):
        load_robot(_descriptor(tmp_path, "pybullet_data:husky/husky.urdf", n=4, link="base_link"))


def test_microtaur_with_four_numbers_for_an_rpy(tmp_path):
    """pybullet_data's microtaur.urdf gives ``rpy="-3.14159 1.57079 0 0"``: PyBullet reads the first three;
    stlctl refused the file. Every link's frame must agree with PyBullet's."""
    rel = "quadruped/microtaur/microtaur.urdf"
    robot = load_robot(_descriptor(tmp_path, f"pybullet_data:{rel}", n=12, link="base_chassis_link"))
    system = robot.make_system()
    try:
        q = np.random.default_rng(0).uniform(-1.0, 1.0, 12)
        system.reset(np.concatenate([q, np.zeros(12)]))
        kin = robot.extra["kinematics"]
        worst = max(np.abs(system.link_pose_sim(link)[0] - kin.link_pose(torch.as_tensor(q), link)[0].numpy()).max()
                    for link in system.links)
        assert worst < 1e-6
    finally:
        system.close()
