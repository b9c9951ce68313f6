"""Gravity compensation of an arm whose `base` rolls or pitches (wall- or ceiling-mounted).

PyBullet's calculateInverseDynamics works in the base frame and ignores the base's orientation, so a
tilted arm got the gravity torques of an upright one: at u = 0 from rest, the iiwa with base rpy
[0.5, 0, 0] moved 1.8 rad in 2 s, upside down 0.1 rad. Gravity is now expressed in the base frame for
the inverse dynamics; an arm at rest with u = 0 stays at rest in any base orientation."""

from __future__ import annotations

import math

import numpy as np
import pytest
import yaml

from stlctl.robots.descriptor import load_robot

JOINTS = [f"lbr_iiwa_joint_{i}" for i in range(1, 8)]


def _arm(rpy: list[float]) -> dict:
    return {
        "system": "urdf", "urdf": "pybullet_data:kuka_iiwa/model.urdf", "joints": JOINTS, "joint_damping": 0.5,
        "base": {"position": [0.2, -0.1, 1.0], "rpy": rpy}, "dt": 0.1, "substeps": 60,
        "state": [f"q{i}" for i in range(7)] + [f"dq{i}" for i in range(7)],
        "controls": {f"u{i}": {"low": -1, "high": 1} for i in range(7)},
        "init": {"low": [0.1, 0.5, 0.2, -1.2, 0.3, 0.9, 0.1] + [0] * 7,
                 "high": [0.1, 0.5, 0.2, -1.2, 0.3, 0.9, 0.1] + [0] * 7},
        "signals": {"p": {"map": "link_position", "link": "lbr_iiwa_link_7"}},
    }


@pytest.mark.parametrize("rpy", [[0.5, 0.0, 0.0], [0.0, -math.pi / 2, 0.3], [math.pi, 0.0, 1.0], [0.0, 0.0, 1.0]],
                         ids=["tilted", "wall", "ceiling", "yaw_only"])
def test_an_arm_at_rest_stays_at_rest_in_any_base_orientation(tmp_path, rpy):
    path = tmp_path / "arm.yaml"
    path.write_text(yaml.safe_dump(_arm(rpy)))
    robot = load_robot(path)
    arm = robot.make_system()
    try:
        x0 = np.asarray(robot.init["low"], dtype=np.float64)
        arm.reset(x0)
        for _ in range(20):
            x = arm.step(np.zeros(7))
        assert np.abs(x - x0).max() < 1e-6, (x - x0).round(4)
        # the simulation keeps the world's gravity; only the inverse dynamics saw it in the base frame
        assert np.allclose(arm._pc.getPhysicsEngineParameters()["gravityAccelerationZ"], -9.81)
    finally:
        arm.close()
