"""A movable joint whose subtree has no inertia about its axis (an all-zero <inertia>, the mass on the
axis): PyBullet never moves it, whatever the torque, and nothing said so. `stlctl check --robot` and
`train` warn about it with the joint-damping warnings."""

from __future__ import annotations

import yaml


def _joint(name: str, parent: str, child: str) -> str:
    return f'<joint name="{name}" type="continuous"><parent link="{parent}"/><child link="{child}"/></joint>'


def test_a_joint_without_inertia_is_warned_about(tmp_path):
    """A link with an all-zero <inertia> and its mass on the joint axis: PyBullet never moves the joint
    (u = 0.5 N*m for 1 s: 0 rad), and nothing said so."""
    from stlctl.robots.descriptor import load_robot
    from stlctl.robots.urdf_stability import damping_warnings

    urdf = tmp_path / "arm.urdf"
    urdf.write_text('<?xml version="1.0"?><robot name="x"><link name="a"/><link name="b"><inertial><mass value="1"/>'
                    '<inertia ixx="0" iyy="0" izz="0" ixy="0" ixz="0" iyz="0"/></inertial></link>'
                    f'{_joint("j", "a", "b")}</robot>')
    descriptor = tmp_path / "arm.yaml"
    descriptor.write_text(yaml.safe_dump({
        "system": "urdf", "urdf": urdf.name, "dt": 0.1, "state": ["q", "dq"], "controls": {"u": {"low": -1, "high": 1}},
        "init": {"low": [0, 0], "high": [0, 0]}, "signals": {"q": {"slice": [0, 1]}}}))
    notes = damping_warnings(load_robot(descriptor))
    assert len(notes) == 1 and "joint j: its effective inertia is 0" in notes[0], notes
    assert "PyBullet does not move a joint without inertia" in notes[0]
