"""``system: urdf``: torch FK from the URDF against PyBullet, the arm's physics contract, errors."""

from __future__ import annotations

import copy
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pybullet as pb
import pytest
import torch
import yaml

from stlctl.robots.descriptor import ROBOTS_DIR, DescriptorError, load_robot
from stlctl.robots.urdf import Kinematics, parse_urdf

torch.set_num_threads(1)
ARMS = ("iiwa", "panda", "baxter")


@pytest.fixture(scope="module", params=ARMS)
def arm(request):
    system = load_robot(request.param).make_system()
    yield system
    system.close()


def _random_q(system: Any, n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    lo, hi = np.maximum(system.q_low, -np.pi), np.minimum(system.q_high, np.pi)
    return rng.uniform(lo, hi, size=(n, system.n))


def test_fk_matches_pybullet_on_every_link(arm):
    """500 random configurations; every link of the URDF (not only the tool) in the world frame."""
    kin: Kinematics = arm.robot.extra["kinematics"]
    qs = _random_q(arm, 500, 0)
    links = [name for name in kin.model.links if name != kin.model.root]
    ours = {name: kin.link_pose(torch.as_tensor(qs), name) for name in links}
    worst_p = worst_r = 0.0
    for k, q in enumerate(qs):
        arm.reset(np.concatenate([q, np.zeros(arm.n)]))
        for name in links:
            p_sim, r_sim = arm.link_pose_sim(name)
            worst_p = max(worst_p, np.abs(ours[name][0][k].numpy() - p_sim).max())
            worst_r = max(worst_r, np.abs(ours[name][1][k].numpy() - r_sim).max())
    assert worst_p < 1e-6 and worst_r < 1e-6, (worst_p, worst_r)


def test_fk_with_a_moved_base_and_prismatic_joints():
    """Panda's fingers are prismatic; a tilted, shifted base enters every frame."""
    model = parse_urdf(Path(__import__("pybullet_data").getDataPath()) / "franka_panda/panda.urdf")
    joints = model.movable_joints()
    assert [model.joint(j).kind for j in joints][-2:] == ["prismatic", "prismatic"]
    base, rpy = [0.3, -0.2, 0.5], [0.2, -0.1, 0.7]
    kin = Kinematics(model, joints, base_xyz=base, base_rpy=rpy)
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(model.path), base, pb.getQuaternionFromEuler(rpy), useFixedBase=True,
                           physicsClientId=cid)
        rng = np.random.default_rng(3)
        lo = np.array([model.joint(j).lower for j in joints])
        hi = np.array([model.joint(j).upper for j in joints])
        qs = rng.uniform(lo, hi, size=(20, len(joints)))
        pos, rot = kin.link_pose(torch.as_tensor(qs), "panda_leftfinger")
        index = {pb.getJointInfo(body, j, physicsClientId=cid)[1].decode(): j
                 for j in range(pb.getNumJoints(body, physicsClientId=cid))}
        for k, q in enumerate(qs):
            for name, v in zip(joints, q, strict=True):
                pb.resetJointState(body, index[name], v, physicsClientId=cid)
            s = pb.getLinkState(body, index["panda_finger_joint1"], computeForwardKinematics=True,
                                physicsClientId=cid)
            assert np.abs(pos[k].numpy() - s[4]).max() < 1e-6
            r_sim = np.array(pb.getMatrixFromQuaternion(s[5])).reshape(3, 3)
            assert np.abs(rot[k].numpy() - r_sim).max() < 1e-6
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("name", ARMS)
def test_signals_batched_differentiable_float32_and_64(name):
    robot = load_robot(name)
    x64 = torch.as_tensor(np.tile(robot.init["low"], (2, 3, 1)), dtype=torch.float64)
    x32 = x64.float().requires_grad_(True)
    s64, s32 = robot.signals_of(x64), robot.signals_of(x32)
    assert s64["p"].shape == (2, 3, 3) and s64["tilt"].shape == (2, 3, 1)
    assert s32["p"].dtype == torch.float32
    torch.testing.assert_close(s32["p"].double(), s64["p"], atol=1e-5, rtol=0)
    (s32["p"].sum() + s32["tilt"].sum()).backward()
    assert torch.isfinite(x32.grad).all() and x32.grad[..., :7].abs().sum() > 0
    assert torch.all(x32.grad[..., 7:] == 0)  # velocities do not move the tool
    q = torch.as_tensor(robot.init["high"][:7], dtype=torch.float64).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda v: robot.signals["p"].fn(v), (q,))


def test_holds_still_and_damping_decays(arm):
    q0 = np.asarray(arm.robot.init["low"][:arm.n]) + 0.05
    x = arm.reset(np.concatenate([q0, np.zeros(arm.n)]))
    for _ in range(6):
        x = arm.step(np.zeros(arm.n))
    assert np.abs(x[:arm.n] - q0).max() < 1e-6 and np.abs(x[arm.n:]).max() < 1e-6  # gravity compensated
    v0 = np.zeros(arm.n)
    v0[0] = 0.5
    x = arm.reset(np.concatenate([q0, v0]))
    x = arm.step(np.zeros(arm.n))
    assert np.all(np.isfinite(x)) and 0 < x[arm.n] < 0.5  # damping slows the spinning joint down


def test_joint_limits_are_enforced_and_the_box_clips(arm):
    q0 = np.asarray(arm.robot.init["low"][:arm.n])
    arm.reset(np.concatenate([q0, np.zeros(arm.n)]))
    for _ in range(30):  # 5 s of the largest torque: every joint runs into a limit
        x = arm.step(np.full(arm.n, 1e3))
    assert np.all(x[:arm.n] <= arm.q_high + 1e-3)
    arm.reset(np.concatenate([q0, np.zeros(arm.n)]))
    clipped = arm.step(arm.u_high)
    arm.reset(np.concatenate([q0, np.zeros(arm.n)]))
    np.testing.assert_array_equal(arm.step(np.full(arm.n, 1e3)), clipped)


def test_render_draws_and_removes_regions(arm, tmp_path):
    regions = [SimpleNamespace(kind="box", lo=(0.5, 0.2, 0.04), hi=(0.6, 0.3, 0.14), name="pick"),
               SimpleNamespace(kind="ball", center=(0.55, 0.0, 0.1), radius=0.08, name="obs")]
    before = pb.getNumBodies(physicsClientId=arm._pc._client)
    out = arm.render(tmp_path / "arm.png", regions, width=80, height=60)
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert pb.getNumBodies(physicsClientId=arm._pc._client) == before


def test_velocity_control_tracks_the_target(tmp_path):
    data = yaml.safe_load((ROBOTS_DIR / "iiwa.yaml").read_text())
    data.update(control="velocity", controls={f"v{i}": {"low": -1.0, "high": 1.0} for i in range(7)})
    robot = load_robot(_write(tmp_path, data))
    system = robot.make_system()
    try:
        system.reset(np.asarray(robot.init["low"]))
        target = np.array([0.3, -0.2, 0.1, 0.2, -0.3, 0.1, 0.5])
        x = system.step(target)
        np.testing.assert_allclose(x[7:], target, atol=1e-3)
    finally:
        system.close()


# ---------------------------------------------------------------- descriptor errors
def _write(tmp_path: Path, data: dict[str, Any], name: str = "arm.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


IIWA = yaml.safe_load((ROBOTS_DIR / "iiwa.yaml").read_text())


def _set(key: str, value: Any) -> dict[str, Any]:
    data = copy.deepcopy(IIWA)
    node, *rest = key.split(".")
    if rest:
        data[node][rest[0]] = value
    elif value is ...:
        del data[node]
    else:
        data[node] = value
    return data


@pytest.mark.parametrize(("key", "value", "where", "words"), [
    ("urdf", "nowhere/arm.urdf", "urdf", "no such URDF file"),
    ("urdf", ..., "urdf", "missing required key"),
    ("urdf", "pybullet_data:plane.obj", "urdf", "cannot read URDF"),
    ("joints", ["lbr_iiwa_joint_1", "elbow"], "joints[1]", "unknown joint 'elbow'"),
    ("joints", ["lbr_iiwa_joint_1", "lbr_iiwa_joint_1"], "joints[1]", "listed twice"),
    ("control", "force", "control", "torque or velocity"),
    ("joint_damping", -1, "joint_damping", ">= 0"),
    ("base", {"position": [0, 0]}, "base.position", "3 numbers"),
    ("signals.p", {"map": "link_position", "link": "hand"}, "signals.p", "unknown link 'hand'"),
    ("signals.tilt", {"map": "link_tilt", "link": "lbr_iiwa_link_7", "axis": [0, 0, 0]}, "signals.tilt", "zero"),
    ("state", [f"s{i}" for i in range(12)], "state", "7 joints need 14 states"),
    ("controls", {f"u{i}": {"low": -1, "high": 1} for i in range(6)}, "controls", "7 joints need 7 controls"),
    ("params", {"stiffness": 1}, "params.stiffness", "unknown parameter"),
    ("scene", {"tables": []}, "scene.tables", "unknown scene key"),
])
def test_descriptor_errors_name_file_and_key(tmp_path, key, value, where, words):
    path = _write(tmp_path, _set(key, value))
    with pytest.raises(DescriptorError) as info:
        load_robot(path)
    assert str(info.value).startswith(f"{path}: {where}: "), str(info.value)
    assert words in str(info.value)


def test_fixed_joint_and_init_outside_limits_are_rejected(tmp_path):
    data = copy.deepcopy(yaml.safe_load((ROBOTS_DIR / "panda.yaml").read_text()))
    data["joints"] = data["joints"][:6] + ["panda_hand_joint"]
    with pytest.raises(DescriptorError, match=r"joints\[6\]: joint 'panda_hand_joint' is fixed, not movable"):
        load_robot(_write(tmp_path, data))
    data = _set("init", {"low": [0.0] * 3 + [-2.5] + [0.0] * 10, "high": [0.0] * 14})
    with pytest.raises(DescriptorError, match=r"init.low\[3\]: -2.5 is outside the limits of lbr_iiwa_joint_4"):
        load_robot(_write(tmp_path, data))


def test_urdf_keys_only_for_system_urdf(tmp_path):
    data = yaml.safe_load((ROBOTS_DIR / "point_mass.yaml").read_text())
    data["joints"] = ["a"]
    with pytest.raises(DescriptorError, match="joints: unknown key"):
        load_robot(_write(tmp_path, data))


def test_relative_urdf_path_and_default_joints(tmp_path):
    """A URDF next to the descriptor; ``joints`` left out = every movable joint."""
    src = Path(__import__("pybullet_data").getDataPath()) / "kuka_iiwa" / "model.urdf"
    (tmp_path / "arm.urdf").write_text(src.read_text().replace('filename="meshes/', f'filename="{src.parent}/meshes/'))
    data = _set("urdf", "arm.urdf")
    del data["joints"]
    robot = load_robot(_write(tmp_path, data))
    assert robot.extra["joints"] == tuple(f"lbr_iiwa_joint_{i}" for i in range(1, 8))
    assert robot.extra["urdf"] == tmp_path / "arm.urdf"


INERTIAL = '<inertial><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>'
TOY = f"""<robot name="toy">
  <link name="base"/>
  <link name="a">{INERTIAL}</link>
  <link name="b">{INERTIAL}</link>
  <link name="c">{INERTIAL}</link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="a"/>
    <origin xyz="0.1 0 0.2" rpy="0.3 -0.2 0.1"/><axis xyz="1 1 0"/>
    <limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="j2" type="continuous"><parent link="a"/><child link="b"/>
    <origin xyz="0 0.3 0" rpy="0 1.0 0"/><axis xyz="0 -1 0"/></joint>
  <joint name="j3" type="prismatic"><parent link="b"/><child link="c"/>
    <origin xyz="0.2 0 0"/><axis xyz="0.3 0.4 0.5"/><limit lower="-0.5" upper="0.5" effort="1" velocity="1"/></joint>
  <joint name="fix" type="fixed"><parent link="c"/><child link="tip"/><origin xyz="0 0 0.1" rpy="0.5 0 0"/></joint>
</robot>"""


def test_fk_general_axes_against_pybullet(tmp_path):
    """Axes that are not +-z (Rodrigues' formula), a continuous joint, an oblique prismatic axis
    that is not of unit length (PyBullet moves by q * axis as written)."""
    path = tmp_path / "toy.urdf"
    path.write_text(TOY)
    model = parse_urdf(path)
    kin = Kinematics(model, ["j1", "j2", "j3"])
    qs = np.random.default_rng(5).uniform([-2, -4, -0.5], [2, 4, 0.5], size=(50, 3))
    cid = pb.connect(pb.DIRECT)
    try:
        body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=cid)
        for link_index, name in enumerate(("a", "b", "c", "tip")):
            pos, rot = kin.link_pose(torch.as_tensor(qs), name)
            for k, q in enumerate(qs):
                for j, v in enumerate(q):
                    pb.resetJointState(body, j, v, physicsClientId=cid)
                s = pb.getLinkState(body, link_index, computeForwardKinematics=True, physicsClientId=cid)
                assert np.abs(pos[k].numpy() - s[4]).max() < 1e-6
                assert np.abs(rot[k].numpy() - np.reshape(pb.getMatrixFromQuaternion(s[5]), (3, 3))).max() < 1e-6
    finally:
        pb.disconnect(cid)


@pytest.mark.parametrize("spec", ["iiwa_reach_avoid", "iiwa_pick_place", "panda_reach_avoid", "panda_pick_place"])
def test_shipped_arm_specs_check_and_their_safety_is_cbf_compatible(spec):
    from stlctl.robots.descriptor import list_descriptors
    from stlctl.spec import load_spec

    assert {"iiwa", "panda", "baxter"} <= {p.stem for p in list_descriptors()}
    robot = load_robot(spec.split("_")[0])
    s = load_spec(ROBOTS_DIR.parent / "specs" / f"{spec}.stl", robot)
    assert s.horizon <= robot.train["run_steps"]
    assert [b.kind for b in s.barriers] == ["affine", "affine", "convex quadratic"]


def test_reset_is_a_full_reset(arm):
    """The same start and controls give the same states whatever ran before (held fingers too)."""
    rng = np.random.default_rng(4)
    x0 = arm.sample_initial_state(rng)
    us = rng.uniform(arm.u_low, arm.u_high, size=(3, arm.n))
    arm.reset(x0)
    first = [arm.step(u) for u in us]
    arm.reset(arm.sample_initial_state(rng))
    for u in us:
        arm.step(-u)
    arm.reset(x0)
    np.testing.assert_array_equal(np.array([arm.step(u) for u in us]), np.array(first))


# ---------------------------------------------------------------- URDFs without effort limits or joint limits
SWING = f"""<robot name="swing">
  <link name="base"/>
  <link name="a"><inertial><origin xyz="0.3 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="b"><inertial><origin xyz="0.3 0 0"/><mass value="1"/>
    <inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial></link>
  <link name="c">{INERTIAL}</link>
  <joint name="j1" type="continuous"><parent link="base"/><child link="a"/><axis xyz="0 1 0"/></joint>
  <joint name="j2" type="continuous"><parent link="a"/><child link="b"/><origin xyz="0.6 0 0"/>
    <axis xyz="0 1 0"/></joint>
  <joint name="j3" type="revolute"><parent link="b"/><child link="c"/><origin xyz="0.6 0 0"/>
    <axis xyz="0 1 0"/><limit lower="0.2" upper="1.0" effort="5" velocity="1"/></joint>
</robot>"""


def _swing(tmp_path: Path, control: str) -> Any:
    """Two continuous joints without <limit> (PyBullet reads effort 0): j1 controlled, j2 and j3
    held (j3 by default at 0, outside its limits [0.2, 1.0])."""
    (tmp_path / "swing.urdf").write_text(SWING)
    data = {"system": "urdf", "urdf": "swing.urdf", "joints": ["j1"], "control": control, "dt": 0.1,
            "substeps": 20, "state": ["q", "dq"], "controls": {"u": {"low": -1, "high": 1}},
            "init": {"low": [0.0, 0.0], "high": [0.0, 0.0]},
            "signals": {"p": {"map": "link_position", "link": "c"}}}
    return load_robot(_write(tmp_path, data)).make_system()


@pytest.mark.parametrize("control", ["torque", "velocity"])
def test_joints_without_an_effort_limit_are_held_and_driven(tmp_path, control):
    """A motor with PyBullet's effort 0 has no force: the held elbow fell and a velocity target did
    nothing. The held j3 sits where the torch kinematics puts it (0 clamped to 0.2)."""
    system = _swing(tmp_path, control)
    try:
        x = system.reset(np.zeros(2))
        held = {j: system._pc.getJointState(system.arm, j)[0] for j, _ in system.held}
        assert held == {1: 0.0, 2: pytest.approx(0.2, abs=1e-12)}
        p = system.robot.signals["p"].fn(torch.as_tensor(x))
        np.testing.assert_allclose(p.numpy(), system.link_pose_sim("c")[0], atol=1e-6)
        target = 0.0 if control == "torque" else 0.3
        for _ in range(5):
            x = system.step(np.array([target]))
        assert abs(system._pc.getJointState(system.arm, 1)[0]) < 1e-3  # held against gravity
        assert abs(system._pc.getJointState(system.arm, 2)[0] - 0.2) < 1e-3
        if control == "velocity":
            assert abs(x[1] - target) < 0.05
        else:
            assert abs(x[0]) < 1e-3  # gravity compensated
    finally:
        system.close()


def test_limits_as_pybullet_reads_them(tmp_path):
    """No lower/upper in <limit> (PyBullet: 0 and -1, no limit), lower > upper (no limit), and a
    revolute joint without <limit>, which PyBullet refuses to load."""
    def joint(limit: str) -> Any:
        (tmp_path / "j.urdf").write_text(TOY.replace('<limit lower="-2" upper="2" effort="1" velocity="1"/>', limit))
        return parse_urdf.__wrapped__(tmp_path / "j.urdf").joint("j1")

    assert (joint('<limit effort="1" velocity="1"/>').lower, joint('<limit effort="1" velocity="1"/>').upper) == (
        -np.inf, np.inf)
    assert joint('<limit lower="1" upper="-1" effort="1" velocity="1"/>').upper == np.inf
    assert (joint('<limit upper="1" effort="1" velocity="1"/>').lower, joint('<limit upper="1"/>').upper) == (0, 1)
    with pytest.raises(ValueError, match="needs <limit"):
        joint("")


def test_pybullet_warnings_stay_off_stdout(tmp_path, capfd):
    """xArm6's URDF makes PyBullet print inertia warnings on its C stdout: they broke --json output."""
    data = {"system": "urdf", "urdf": "pybullet_data:xarm/xarm6_robot.urdf", "dt": 0.1,
            "state": [f"q{i}" for i in range(6)] + [f"dq{i}" for i in range(6)],
            "controls": {f"u{i}": {"low": -1, "high": 1} for i in range(6)},
            "init": {"low": [0.0] * 12, "high": [0.0] * 12}, "signals": {"q": {"slice": [0, 6]}}}
    load_robot(_write(tmp_path, data, "xarm.yaml")).make_system().close()
    assert capfd.readouterr().out == ""


def test_a_urdf_pybullet_refuses_is_a_urdf_error_with_pybullet_s_reason(tmp_path):
    """A collision mesh that is not there: PyBullet refuses the file. That was a pybullet.error
    traceback at the first run, its reason printed on stdout."""
    mesh = '<collision><geometry><mesh filename="meshes/nothere.stl"/></geometry></collision></link>'
    (tmp_path / "toy.urdf").write_text(TOY.replace(f'{INERTIAL}</link>', f"{INERTIAL}{mesh}", 1))
    data = {"system": "urdf", "urdf": "toy.urdf", "joints": ["j1"], "dt": 0.1, "state": ["q", "dq"],
            "controls": {"u": {"low": -1, "high": 1}}, "init": {"low": [0.0, 0.0], "high": [0.1, 0.0]},
            "signals": {"p": {"map": "link_position", "link": "tip"}}}
    robot = load_robot(_write(tmp_path, data))
    with pytest.raises(DescriptorError, match=r"urdf: PyBullet cannot load .*toy.urdf: .*cannot find 'meshes/noth"):
        robot.make_system()


def test_the_default_camera_frames_the_arm_and_the_scene():
    """Without scene.camera the view was fixed on (0.4, 0, 0.3) at 2.2 m (or the scene items'
    mean): a long arm, or one without a scene, was mostly outside the picture."""
    from stlctl.robots.arm_scene import camera_target

    links = [(0.0, 0.0, 0.0), (0.0, 2.0, 0.0)]
    target, distance = camera_target({}, links)
    assert target == [0.0, 1.0, 0.0] and distance >= 3.0
    target, distance = camera_target({"balls": [{"center": [1.0, 0.0, 0.0], "radius": 0.1}]}, [(0.0, 0.0, 0.0)])
    assert target == [0.5, 0.0, 0.0] and distance == 2.2
    assert camera_target({"camera": {"target": [1, 2, 3], "distance": 1.5}}, links) == ([1.0, 2.0, 3.0], 1.5)
