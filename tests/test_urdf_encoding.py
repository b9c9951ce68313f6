"""A URDF with bytes that are not UTF-8 (a hand-written file saved as Latin-1: a German comment, a joint
named "Gelenk_ä"). PyBullet's tinyxml2 loads it; stlctl refused it ("not well-formed (invalid token)").
It reads such bytes as Latin-1, and the names PyBullet returns the same way, so the torch kinematics
and the simulated arm agree."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pybullet_data
import pytest
import torch
import yaml

from stlctl.robots.descriptor import load_robot

SOURCE = Path(pybullet_data.getDataPath()) / "TwoJointRobot_w_fixedJoints.urdf"


def _latin1_urdf(tmp_path: Path, names: bool) -> Path:
    data = SOURCE.read_bytes()
    i = data.index(b"<robot")
    data = data[:i] + b"<!-- Gelenkarm mit zwei Gel\xe4nken -->\n" + data[i:]
    if names:
        data = data.replace(b'"joint_1"', b'"Gel\xe4nk_1"').replace(b'"link_2"', b'"Gr\xfcn_2"')
    path = tmp_path / "arm.urdf"
    path.write_bytes(data)
    return path


@pytest.mark.parametrize("names", [False, True], ids=["comment", "names"])
def test_a_latin1_urdf_loads_and_its_kinematics_match_pybullet(tmp_path, names):
    urdf = _latin1_urdf(tmp_path, names)
    joint, link = ("Gelänk_1", "Grün_2") if names else ("joint_1", "link_2")
    descriptor = tmp_path / "arm.yaml"
    descriptor.write_text(yaml.safe_dump({
        "system": "urdf", "urdf": urdf.name, "joints": [joint, "joint_2"], "dt": 0.1, "substeps": 20,
        "state": ["q1", "q2", "dq1", "dq2"], "controls": {"u1": {"low": -1, "high": 1}, "u2": {"low": -1, "high": 1}},
        "init": {"low": [0, 0, 0, 0], "high": [0, 0, 0, 0]},
        "signals": {"p": {"map": "link_position", "link": link}}}, allow_unicode=True), encoding="utf-8")
    robot = load_robot(descriptor)
    arm = robot.make_system()
    try:
        x = np.array([0.4, -0.7, 0.0, 0.0])
        arm.reset(x)
        sim = arm.link_pose_sim(link)[0]
        fk = robot.signals["p"].fn(torch.tensor(x)).numpy()
        assert np.allclose(sim, fk, atol=1e-6), (sim, fk)
        assert np.all(np.isfinite(arm.step(np.array([0.5, -0.5]))))
    finally:
        arm.close()
