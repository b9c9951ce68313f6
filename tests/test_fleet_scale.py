"""Fleets of 6 and 12 Create 2 robots (robots/firefighting{6,12}.yaml, specs/firefighting{6,12}.stl).

The descriptors load, the specs check against them with every pairwise distance row a CBF row,
the scripted reference (tests/reference/fleet.py) satisfies the specs in the PyBullet physics
(robustness by stlctl's classical semantics, which tests/test_rtamt_oracle.py pins), and the filter
at 12 robots (24 controls, 66 + 48 rows) returns a feasible control in the box that keeps every
pair apart on a known kinematic model; the pruned program gives the full program's control.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from reference.fleet import run_reference

import stlctl.safety.cbf as cbf_module
from stlctl.api.specs import check_spec
from stlctl.robots.descriptor import load_robot
from stlctl.robots.ground_scene import scene_regions
from stlctl.safety import CBFConfig, CBFFilter
from stlctl.spec.robustness import compile_formula

torch.set_num_threads(1)
D_SAFE = 0.45  # const d in the specs


@pytest.mark.parametrize("n", [6, 12])
def test_descriptor_loads(n):
    robot = load_robot(f"firefighting{n}")
    assert (robot.n_state, robot.n_control, robot.params["n_robots"]) == (4 * n, 2 * n, n)
    assert robot.control_names[-2:] == (f"v{n}", f"omega{n}")
    assert robot.sincos_pairs == tuple((4 * k + 2, 4 * k + 3) for k in range(n))
    assert len(robot.train["cbf"]["weights"]) == 2 * n
    x = torch.arange(4.0 * n).reshape(1, -1)
    assert robot.signals_of(x)[f"p{n}"].tolist() == [[4.0 * n - 4, 4.0 * n - 3]]
    system = robot.make_system()
    try:
        x0 = system.sample_initial_state(np.random.default_rng(0)).reshape(n, 4)
        d = np.linalg.norm(x0[:, None, :2] - x0[None, :, :2], axis=-1) + np.eye(n) * 9
        assert d.min() >= 0.55
        assert np.allclose(system.reset(x0.reshape(-1)).reshape(n, 4), x0, atol=1e-6)
    finally:
        system.close()


@pytest.mark.parametrize("n, pairs", [(6, 15), (12, 66)])
def test_spec_checks_with_pairwise_rows(n, pairs):
    checked = check_spec(f"firefighting{n}", f"firefighting{n}")
    spec, robot = checked.spec, checked.robot
    assert spec.horizon == 45 == robot.train["run_steps"]
    kinds = [b.kind for b in spec.barriers]
    assert kinds.count("convex quadratic") == pairs and kinds.count("affine") == 4 * n
    assert len(kinds) == pairs + 4 * n
    arena, scene = scene_regions(robot)
    scene = {**scene, "arena": arena}
    for name, reg in spec.regions.items():
        assert np.allclose(reg.lo, scene[name].lo) and np.allclose(reg.hi, scene[name].hi), name


@pytest.mark.parametrize("n, starts", [(6, 8), (12, 4)])
def test_scripted_reference_satisfies(n, starts):
    """100 of 100 starts each when measured (docs/benchmarks/scale.md); a few here."""
    checked = check_spec(f"firefighting{n}", f"firefighting{n}")
    robot, rob = checked.robot, compile_formula(checked.spec.formula)
    system, rng = robot.make_system(), np.random.default_rng(7)
    try:
        xs = np.stack([run_reference(robot, system.sample_initial_state(rng), system=system)
                       for _ in range(starts)])
    finally:
        system.close()
    rho = rob(robot.signals_of(torch.as_tensor(xs))).numpy()
    assert (rho > 0).all(), rho


def kinematic_model(robot, dt: float):
    """Unicycle kinematics, affine in u: p' = p + dt v (c, s); (s, c)' = (s, c) + dt omega (c, -s)."""
    n = robot.n_state // 4

    def dynamics(x):
        G = np.zeros((4 * n, 2 * n))
        for k in range(n):
            s, c = x[4 * k + 2], x[4 * k + 3]
            G[4 * k:4 * k + 4, 2 * k] = dt * c, dt * s, 0.0, 0.0
            G[4 * k + 2:4 * k + 4, 2 * k + 1] = dt * c, -dt * s
        return np.asarray(x, dtype=np.float64), G

    return dynamics, lambda x, u: np.eye(4 * n) * 1e-6


def crowded_states(n: int, rng: np.random.Generator, k: int) -> list[tuple[np.ndarray, np.ndarray]]:
    """Robots in pairs 0.55-0.7 m apart driving at each other at 0.3 m/s (u_nom), in the arena."""
    out = []
    for _ in range(k):
        x, u = np.zeros((n, 4)), np.zeros((n, 2))
        for j in range(0, n, 2):
            centre = np.array([1.0 + 2.0 * (j // 2 % 4), 2.0 + 4.0 * (j // 8)]) + rng.uniform(0, 0.5, 2)
            a, gap = rng.uniform(-math.pi, math.pi), rng.uniform(0.55, 0.7)
            e = np.array([math.cos(a), math.sin(a)])
            x[j, :2], x[j + 1, :2] = centre - e * gap / 2, centre + e * gap / 2
            x[j, 2:], x[j + 1, 2:] = (e[1], e[0]), (-e[1], -e[0])      # facing each other
            u[j], u[j + 1] = (0.3, 0.0), (0.3, 0.0)         # next gap 0.35-0.5 m without the filter
        out.append((x.reshape(-1), u.reshape(-1)))
    return out


def test_filter_at_12_robots_feasible_and_safe(monkeypatch):
    checked = check_spec("firefighting12", "firefighting12")
    spec, robot = checked.spec, checked.robot
    dynamics, covariance = kinematic_model(robot, robot.dt)
    cfg = CBFConfig(alpha=0.5, weights=tuple(robot.train["cbf"]["weights"]))
    filt = CBFFilter(spec.barriers, robot, dynamics, covariance, cfg)
    assert (filt.R, filt.m) == (66 + 48, 24)
    full = CBFFilter(spec.barriers, robot, dynamics, covariance, cfg)
    monkeypatch.setattr(cbf_module, "PRUNE_MIN_ROWS", 10 ** 9)  # `full` solves every row from here on
    lo, hi = np.asarray(robot.u_low), np.asarray(robot.u_high)
    for x, u_nom in crowded_states(12, np.random.default_rng(3), 5):
        monkeypatch.setattr(cbf_module, "PRUNE_MIN_ROWS", 16)
        u, info = filt.certify(x, u_nom, 0)
        monkeypatch.setattr(cbf_module, "PRUNE_MIN_ROWS", 10 ** 9)
        u_full, _ = full.certify(x, u_nom, 0)
        assert not info["infeasible"] and info["modified"], info["status"]
        assert np.all(u >= lo - 1e-12) and np.all(u <= hi + 1e-12)
        assert np.abs(u - u_full).max() < 1e-4
        F, G = dynamics(x)
        b0 = pair_barriers(x)
        assert np.any(pair_barriers(F + G @ u_nom) < (1 - cfg.alpha) * b0)   # the nominal breaks the CBF rule
        b1 = pair_barriers(F + G @ u)                                      # the filtered control keeps it
        assert b1.min() >= 0.0 and np.all(b1 + 1e-7 >= (1 - cfg.alpha) * b0)


def pair_barriers(x: np.ndarray) -> np.ndarray:
    """``|p_i - p_j|^2 - d^2`` over the 66 pairs i < j."""
    p = x.reshape(-1, 4)[:, :2]
    i, j = np.triu_indices(len(p), 1)
    return ((p[i] - p[j]) ** 2).sum(1) - D_SAFE ** 2
