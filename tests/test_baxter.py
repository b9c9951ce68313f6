"""Baxter left arm on ``system: urdf``: parity with the dedicated module it replaced, physics
contract, and satisfiability of phi_1.

``fixtures/baxter_legacy.npz`` was recorded with the removed ``stlctl/robots/baxter.py`` and
``baxter_kinematics.py`` (commit c243438): tool point and tilt on 200 random states, and 6 steps
of the simulated arm under random torques. FK against PyBullet is in test_urdf.py.
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import torch
from reference.baxter import run_reference

from stlctl.robots.descriptor import load_robot
from stlctl.robots.urdf_arm import UrdfArm

torch.set_num_threads(1)
Q0 = np.array([-0.6, -0.75, 0.0, 0.75, 0.0, 1.46, 0.0])
X0 = np.concatenate([Q0, np.zeros(7)])


@pytest.fixture(scope="module")
def robot():
    return load_robot("baxter")


@pytest.fixture(scope="module")
def arm(robot):
    system = robot.make_system()
    yield system
    system.close()


def test_descriptor_loads(robot):
    assert robot.system == "urdf" and robot.substeps == 200 and robot.extra["joint_damping"] == 0.7
    assert robot.dt == pytest.approx(1 / 6)
    assert robot.n_state == 14 and robot.n_control == 7
    assert robot.u_high == (8.0,) * 4 + (3.0,) * 3 and robot.u_low == (-8.0,) * 4 + (-3.0,) * 3
    assert robot.signal_dims() == {"p": 3, "tilt": 1, "q": 7, "dq": 7}
    np.testing.assert_allclose(np.array(robot.init["low"][:7]) + 0.1, Q0)
    sig = robot.signals_of(torch.as_tensor(X0).expand(2, 3, 14))
    assert sig["p"].shape == (2, 3, 3) and sig["tilt"].shape == (2, 3, 1)
    # q0 puts the gripper 0.36 m above the table, in front of the body plane, pointing down
    np.testing.assert_allclose(sig["p"][0, 0].numpy(), [0.8501, 0.4065, 0.2030], atol=1e-4)
    assert np.degrees(sig["tilt"][0, 0, 0].item()) == pytest.approx(6.35, abs=0.01)


LEGACY = np.load(Path(__file__).parent / "fixtures" / "baxter_legacy.npz")


def test_signals_identical_to_the_dedicated_module(robot):
    # identical to the last bits a CPU's float64 kernels round: bit for bit on the Intel Xeon the
    # fixture was written on, 1 ulp (1.1e-16 m) apart in 5 of 600 numbers on an AMD EPYC
    sig = robot.signals_of(torch.as_tensor(LEGACY["x"]))
    np.testing.assert_allclose(sig["p"].numpy(), LEGACY["p"], rtol=0, atol=1e-14)
    np.testing.assert_allclose(sig["tilt"].numpy(), LEGACY["tilt"], rtol=0, atol=1e-14)


def test_dynamics_identical_to_the_dedicated_module(arm):
    arm.reset(LEGACY["x0"])
    traj = np.stack([LEGACY["x0"]] + [arm.step(u) for u in LEGACY["us"]])
    np.testing.assert_allclose(traj, LEGACY["traj"], rtol=0, atol=1e-9)


def test_signal_maps_differentiable(robot):
    x = torch.as_tensor(np.tile(X0, (4, 1)), dtype=torch.float32).requires_grad_(True)
    sig = robot.signals_of(x)
    (sig["p"].sum() + sig["tilt"].sum()).backward()
    assert torch.isfinite(x.grad).all() and x.grad[:, :7].abs().sum() > 0
    assert torch.all(x.grad[:, 7:] == 0)  # velocities do not move the tool point


def test_holds_still_under_zero_input(arm):
    x = arm.reset(X0)
    for _ in range(12):  # 2 s
        x = arm.step(np.zeros(7))
    assert np.abs(x[:7] - Q0).max() < 1e-3 and np.abs(x[7:]).max() < 1e-3


def test_damping_is_applied_and_stable(arm):
    x = arm.reset(np.concatenate([Q0, [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0]]))
    x = arm.step(np.zeros(7))
    assert np.all(np.isfinite(x)) and abs(x[13]) < 0.02  # the wrist's 1 ms damping time constant


def test_torque_box_is_applied(arm):
    rng = np.random.default_rng(1)
    big = rng.choice([-1.0, 1.0], size=(6, 7)) * 1e3
    arm.reset(X0)
    huge = np.stack([arm.step(u) for u in big])
    arm.reset(X0)
    clipped = np.stack([arm.step(np.clip(u, arm.u_low, arm.u_high)) for u in big])
    np.testing.assert_array_equal(huge, clipped)
    assert np.abs(huge[-1, :7] - Q0).max() > 0.05  # the saturated torques did move the arm


def test_deterministic_and_independent_instances(robot, arm):
    rng = np.random.default_rng(2)
    x0, us = arm.sample_initial_state(rng), rng.uniform(arm.u_low, arm.u_high, size=(6, 7))
    other = UrdfArm(robot)
    try:
        arm.reset(x0)
        other.reset(X0)
        run_a = [arm.step(u) for u in us]
        for u in us:  # interleaved stepping of a second client must not disturb the first
            other.step(-u)
        arm.reset(x0)
        other.reset(x0)
        run_b = [arm.step(u) for u in us]
        run_c = [other.step(u) for u in us]
    finally:
        other.close()
    np.testing.assert_array_equal(np.array(run_a), np.array(run_b))
    np.testing.assert_array_equal(np.array(run_a), np.array(run_c))


# --- classical robustness of phi_1, by hand (to be replaced by stlctl.spec once it exists) --------
PICK = (np.array([0.65, 0.50, -0.12]), np.array([0.75, 0.60, -0.02]))
PLACE = (np.array([0.65, 0.05, -0.12]), np.array([0.75, 0.15, -0.02]))
OBS_C, OBS_R = np.array([0.70, 0.325, -0.055]), 0.10


def _box(p: np.ndarray, box: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    return np.minimum(p - box[0], box[1] - p).min(axis=-1)  # signed margin to the nearest face


def _eventually_always(m: np.ndarray, a: int, b: int, hold: int) -> float:
    return max(m[k:k + hold + 1].min() for k in range(a, b + 1))


def phi1_robustness(states: np.ndarray) -> float:
    """rho of phi_1 at t = 0, steps of 1/6 s: F[0,15] G[0,3] pick, F[18,33] G[0,3] place, G[0,36]."""
    sig = load_robot("baxter").signals_of(torch.as_tensor(states, dtype=torch.float64))
    p, tilt = sig["p"].numpy(), sig["tilt"].numpy()[:, 0]
    assert len(p) == 37
    return min(_eventually_always(_box(p, PICK), 0, 15, 3),
               _eventually_always(_box(p, PLACE), 18, 33, 3),
               (np.radians(30.0) - tilt).min(),
               (p[:, 0] - 0.50).min(), (p[:, 2] + 0.155).min(),
               (np.linalg.norm(p - OBS_C, axis=1) - OBS_R).min())


def test_robustness_by_hand_rejects_holding_still(arm):
    arm.reset(X0)
    states = np.stack([X0] + [arm.step(np.zeros(7)) for _ in range(36)])
    assert phi1_robustness(states) < 0  # never reaches pick or place


@pytest.mark.slow
def test_reference_satisfies_phi1(arm):
    rng = np.random.default_rng(7)
    start = time.perf_counter()
    # 20 starts, as the URDF arms' references (tests/test_urdf_reference.py): 40 of the first 40 from
    # this seed satisfy phi_1, the least by 0.042; 100 starts took 81 s of the suite
    rho = np.array([phi1_robustness(run_reference(arm, arm.sample_initial_state(rng))) for _ in range(20)])
    elapsed = time.perf_counter() - start
    print(f"reference: {int((rho > 0).sum())}/20 satisfy phi_1, min rho {rho.min():.4f}, "
          f"median {np.median(rho):.4f}, {elapsed:.1f} s")
    assert (rho > 0).sum() >= 19
