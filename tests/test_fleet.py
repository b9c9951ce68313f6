"""Ground robots: the Create 2 fleet in PyBullet, the point mass, their descriptors and specs.

The specs' classical robustness is computed here by hand in numpy (box membership = min over
faces, disc = radius - distance, F = max and G = min over step windows), mirroring
specs/firefighting.stl, specs/reach_avoid.stl and specs/point_mass_reach.stl line by line.
"""

from __future__ import annotations

import math
import struct
import time
import zlib
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch
from reference.fleet import run_reference

from stlctl.robots.descriptor import ROBOTS_DIR, load_robot
from stlctl.robots.fleet import BODY_RADIUS, Fleet
from stlctl.robots.ground_scene import scene_regions
from stlctl.robots.point_mass import PointMass
from stlctl.robots.system import signal_maps

torch.set_num_threads(1)
SPECS = ROBOTS_DIR.parent / "specs"
D_SAFE = 0.45  # const d in specs/firefighting.stl


@pytest.fixture(scope="module")
def unicycle():
    system = load_robot("unicycle").make_system()
    yield system
    system.close()


@pytest.fixture(scope="module")
def fleet():
    system = load_robot("firefighting").make_system()
    yield system
    system.close()


def _drive(system, x0, u, steps):
    xs = [system.reset(np.asarray(x0, dtype=np.float64))]
    for k in range(steps):
        xs.append(system.step(u[k] if np.ndim(u) == 2 else u))
    return np.stack(xs)


# ---------------------------------------------------------------- dynamics


def test_straight_line_speed_tracks_command(unicycle):
    xs = _drive(unicycle, [1.0, 1.5, 0.0, 1.0], [0.5, 0.0], 9)
    speed = np.linalg.norm(np.diff(xs[:, :2], axis=0), axis=1) / unicycle.dt
    # Step 1 includes the spin-up: a mean of >= 0.55 v means full speed within 0.3 s
    # (constant acceleration to v at t_r gives a mean of v (1 - t_r / (2 dt))), and < 0.49 v
    # means the motors do take time: the learner sees acceleration, not a kinematic model.
    assert 0.55 * 0.5 <= speed[0] < 0.98 * 0.5
    assert np.all(np.abs(speed[1:] - 0.5) <= 0.05 * 0.5), speed
    assert np.max(np.abs(xs[:, 1] - 1.5)) < 0.01 and np.max(np.abs(xs[:, 2])) < 0.01  # straight


@pytest.mark.parametrize("v, omega", [(0.0, 1.0), (0.5, -1.0), (0.75, 1.5)])
def test_turn_rate_tracks_command(unicycle, v, omega):
    xs = _drive(unicycle, [2.5, 1.5, 0.0, 1.0], [v, omega], 8)
    yaw = np.unwrap(np.arctan2(xs[:, 2], xs[:, 3]))
    rate = np.diff(yaw) / unicycle.dt
    assert np.all(np.abs(rate[2:] - omega) <= 0.05 * abs(omega)), rate
    assert np.allclose(xs[:, 2] ** 2 + xs[:, 3] ** 2, 1.0)
    if v == 0.0:  # turning in place about the axle midpoint
        assert np.max(np.linalg.norm(xs[:, :2] - xs[0, :2], axis=1)) < 0.01


def test_same_start_and_controls_give_identical_trajectory(fleet):
    rng = np.random.default_rng(3)
    x0 = fleet.sample_initial_state(rng)
    u = rng.uniform(fleet.u_low, fleet.u_high, size=(12, 6))
    a = _drive(fleet, x0, u, 12)
    _drive(fleet, fleet.sample_initial_state(rng), u[::-1], 12)  # something else in between
    b = _drive(fleet, x0, u, 12)
    other = load_robot("firefighting").make_system()
    try:
        c = _drive(other, x0, u, 12)
    finally:
        other.close()
    assert np.array_equal(a, b) and np.array_equal(a, c)
    assert np.linalg.norm(a[-1] - a[0]) > 0.5  # the robots did move


def test_a_step_after_reset_does_not_depend_on_earlier_episodes():
    # PyBullet keeps warm-started contact impulses across moved bodies; with 12 robots the first step
    # after a reset used to differ by up to 4e-5 between repeats of the same one-step episode (seed 1:
    # the first two draws showed it).
    robot = load_robot("firefighting12")
    sim = robot.make_system()
    rng = np.random.default_rng(1)
    lo, hi = np.asarray(robot.u_low), np.asarray(robot.u_high)
    try:
        for _ in range(2):
            x0, u = sim.sample_initial_state(rng), rng.uniform(lo, hi)
            steps = []
            for _ in range(3):
                sim.reset(x0)
                steps.append(sim.step(u))
            np.testing.assert_array_equal(steps[1], steps[0])
            np.testing.assert_array_equal(steps[2], steps[0])
    finally:
        sim.close()


def test_controls_are_clipped_to_the_box(fleet):
    x0 = np.array([1.0, 4.0, 0.0, 1.0, 1.0, 6.0, 0.0, 1.0, 9.0, 5.0, 0.0, -1.0])
    wild = np.array([2.0, 9.0, -1.0, -9.0, 0.3, 0.2])
    boxed = np.array([0.75, math.pi / 2, 0.0, -math.pi / 2, 0.3, 0.2])
    assert np.allclose(fleet.wheel_targets(wild), fleet.wheel_targets(boxed))
    a, b = _drive(fleet, x0, wild, 4), _drive(fleet, x0, boxed, 4)
    assert np.array_equal(a, b)
    assert np.linalg.norm(a[-1, 4:6] - a[0, 4:6]) < 0.01  # v = -1 clipped to 0: robot 2 only turns
    assert a[-1, 0] > a[0, 0] + 0.5


def test_reset_places_robots_exactly(fleet):
    x0 = fleet.sample_initial_state(np.random.default_rng(5))
    assert np.allclose(fleet.reset(x0), x0, atol=1e-9)
    with pytest.raises(ValueError, match="12 finite numbers"):
        fleet.reset(x0[:8])


@pytest.mark.parametrize("name", ["firefighting", "unicycle"])
def test_initial_states_in_regions_and_apart(name):
    robot = load_robot(name)
    system = robot.make_system()
    try:
        rng = np.random.default_rng(0)
        xs = np.stack([system.sample_initial_state(rng) for _ in range(300)]).reshape(300, system.n, 4)
        for k, (region, lo, hi) in enumerate(system.starts):
            assert np.all(region.margin(xs[:, k, :2]) >= 0)
            heading = np.arctan2(xs[:, k, 2], xs[:, k, 3])
            offset = np.mod(heading - lo, 2 * np.pi)  # the range may wrap through +-pi
            assert np.all(offset <= hi - lo + 1e-9)
            assert np.ptp(offset) > 0.8 * (hi - lo)  # the whole range is used
        assert np.allclose(xs[..., 2] ** 2 + xs[..., 3] ** 2, 1.0)
        assert system.min_separation >= 2 * BODY_RADIUS + 0.02
        for i in range(system.n):
            for j in range(i + 1, system.n):
                assert np.all(np.linalg.norm(xs[:, i, :2] - xs[:, j, :2], axis=1) >= system.min_separation)
    finally:
        system.close()


# ---------------------------------------------------------------- descriptors, specs, maps


def test_descriptors_load():
    ff, uni, pm = load_robot("firefighting"), load_robot("unicycle"), load_robot("point_mass")
    assert (ff.n_state, ff.n_control, ff.dt) == (12, 6, pytest.approx(1 / 3))
    assert ff.control_names == ("v1", "omega1", "v2", "omega2", "v3", "omega3")
    assert ff.u_low[:2] == (0.0, -math.pi / 2) and ff.u_high[:2] == (0.75, math.pi / 2)
    assert ff.sincos_pairs == ((2, 3), (6, 7), (10, 11))
    assert {k: v for k, v in ff.signal_dims().items() if k.startswith("p")} == {"p1": 2, "p2": 2, "p3": 2}
    states = torch.arange(12.0).reshape(1, 12)
    assert ff.signals_of(states)["p3"].tolist() == [[8.0, 9.0]]
    assert (uni.n_state, uni.n_control, uni.params["n_robots"]) == (4, 2, 1)
    assert (pm.n_state, pm.n_control, pm.system) == (4, 2, "point_mass")
    assert isinstance(uni.make_system(), Fleet) and isinstance(pm.make_system(), PointMass)


@pytest.mark.parametrize("spec, robot, horizon", [("firefighting", "firefighting", 45),
                                                   ("reach_avoid", "unicycle", 30),
                                                   ("point_mass_reach", "point_mass", 20)])
def test_spec_parses_and_its_regions_match_the_scene(spec, robot, horizon):
    from stlctl.spec import load_spec

    rs = load_robot(robot)
    s = load_spec(SPECS / f"{spec}.stl", rs)
    assert s.horizon == horizon == rs.train["run_steps"]
    arena, scene = scene_regions(rs)
    scene = {**scene, "arena": arena}
    for name, reg in s.regions.items():
        mine = scene[name]
        assert reg.kind == mine.kind, name
        if reg.kind == "box":
            assert np.allclose(reg.lo, mine.lo) and np.allclose(reg.hi, mine.hi), name
        else:
            assert np.allclose(reg.center, mine.center) and reg.radius == pytest.approx(mine.radius), name
    kinds = {"affine", "convex quadratic", "concave quadratic"}
    assert s.barriers and all(b.kind in kinds for b in s.barriers)


def test_heading_maps_are_differentiable():
    maps = signal_maps()
    dim, fn = maps["fleet_heading"].make(SimpleNamespace(params={"n_robots": 3}), robot=2)
    th = torch.tensor([0.3, -2.0, 3.0], dtype=torch.float64)
    x = torch.zeros(3, 12, dtype=torch.float64)
    x[:, 6], x[:, 7] = torch.sin(th), torch.cos(th)
    x.requires_grad_(True)
    out = fn(x)
    assert dim == 1 and out.shape == (3, 1) and torch.allclose(out[:, 0], th)
    out.sum().backward()
    assert torch.allclose(x.grad[:, 6], torch.cos(th)) and torch.allclose(x.grad[:, 7], -torch.sin(th))
    dim, fn = maps["fleet_direction"].make(SimpleNamespace(params={}), robot=1)
    assert dim == 2 and torch.equal(fn(torch.tensor([[0.0, 0.0, 0.6, 0.8]])), torch.tensor([[0.8, 0.6]]))
    with pytest.raises(ValueError, match="does not exist"):
        maps["fleet_heading"].make(SimpleNamespace(params={"n_robots": 3}), robot=4)


def _png_size_and_pixels(path: Path) -> tuple[int, int, np.ndarray]:
    data = path.read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    w, h = struct.unpack(">II", data[16:24])
    idat, pos = b"", 8
    while pos < len(data):
        n, tag = struct.unpack(">I", data[pos:pos + 4])[0], data[pos + 4:pos + 8]
        if tag == b"IDAT":
            idat += data[pos + 8:pos + 8 + n]
        pos += 12 + n
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(h, 1 + 3 * w)
    assert np.all(rows[:, 0] == 0)  # filter type None, as written
    return w, h, rows[:, 1:].reshape(h, w, 3)


def test_render_draws_regions_and_robots(fleet, tmp_path):
    from stlctl.spec import load_spec

    fleet.reset(fleet.sample_initial_state(np.random.default_rng(1)))
    spec_regions = list(load_spec(SPECS / "firefighting.stl", fleet.robot).regions.values())
    w, h, with_regions = _png_size_and_pixels(fleet.render(tmp_path / "a.png", spec_regions, 320, 240))
    _, _, bare = _png_size_and_pixels(fleet.render(tmp_path / "b.png", [], 320, 240))
    assert (w, h) == (320, 240)
    changed = np.any(with_regions != bare, axis=-1).mean()
    assert 0.05 < changed < 0.5  # the regions cover part of the picture, translucently
    assert len(np.unique(bare.reshape(-1, 3), axis=0)) > 10  # floor, frame and shaded robots


# ---------------------------------------------------------------- point mass


def test_point_mass_integrates_exactly_and_fast():
    pm = load_robot("point_mass").make_system()
    x = pm.reset(np.array([0.1, -0.2, 0.3, 0.0]))
    dt, a = pm.dt, np.array([0.5, -1.0])
    for _ in range(8):
        x = pm.step(np.array([0.5, -7.0]))  # ay clipped to -1
    t = 8 * dt
    assert np.allclose(x[:2], [0.1 + 0.3 * t + a[0] * t * t / 2, -0.2 + a[1] * t * t / 2], atol=1e-12)
    assert np.allclose(x[2:], [0.3 + a[0] * t, a[1] * t], atol=1e-12)
    n, t0 = 20000, time.perf_counter()
    for _ in range(n):
        pm.step(a)
    assert n / (time.perf_counter() - t0) >= 5000


def _classical_reach_avoid(robot, ps: np.ndarray, reach: int, stay: int, horizon: int) -> float:
    """F[0, reach] G[0, stay] (p in goal) and G[0, horizon] (p not in obs) and G[0, horizon] (p in arena)."""
    arena, reg = scene_regions(robot)
    goal = reg["goal"].margin(ps)
    held = max(goal[t:t + stay + 1].min() for t in range(reach + 1))
    clear = (-reg["obs"].margin(ps))[:horizon + 1].min()
    return float(min(held, clear, arena.margin(ps)[:horizon + 1].min()))


def test_point_mass_spec_is_satisfiable():
    robot = load_robot("point_mass")
    pm, rng, good = robot.make_system(), np.random.default_rng(0), 0
    for _ in range(100):
        x = pm.reset(pm.sample_initial_state(rng))
        via = np.array([0.0, 0.75 if x[1] >= 0 else -0.75])
        xs = [x]
        for _ in range(20):  # PD to a waypoint beside the obstacle, then to the goal centre
            target = via if x[0] < -0.1 else np.array([1.2, 0.0])
            x = pm.step(2.0 * (target - x[:2]) - 2.0 * x[2:])
            xs.append(x)
        good += _classical_reach_avoid(robot, np.stack(xs)[:, :2], 16, 4, 20) > 0
    assert good == 100


# ---------------------------------------------------------------- reference controllers


def _classical_firefighting(robot, xs: np.ndarray) -> float:
    """specs/firefighting.stl with dt = 1/3 s: 8 s = 24, 10 s = 30, 15 s = 45 steps."""
    arena, reg = scene_regions(robot)
    ps = xs.reshape(len(xs), 3, 4)[:, :, :2]

    def inside(name, k):
        return reg[name].margin(ps[:, k])

    terms = [inside("fire", 0)[0:25].max(), inside("hospital", 0)[24:46].max(),
             inside("fire", 1)[0:25].max(), inside("hospital", 1)[24:46].max(),
             inside("hydrant", 2)[0:31].max(), inside("fire", 2)[30:46].min()]
    for i, j in ((0, 1), (0, 2), (1, 2)):
        terms.append((np.linalg.norm(ps[:, i] - ps[:, j], axis=1) - D_SAFE)[:46].min())
    terms += [arena.margin(ps[:, k])[:46].min() for k in range(3)]
    return float(min(terms))


@pytest.mark.slow
@pytest.mark.parametrize("name", ["firefighting", "unicycle"])
def test_reference_controller_satisfies_spec(name):
    robot = load_robot(name)
    system, rng = robot.make_system(), np.random.default_rng(2024)
    try:
        rho = []
        for _ in range(40):  # fire-fighting: 40 of these 40 positive, the least by 0.10 (100 took 26 s of the suite)
            xs = run_reference(robot, system.sample_initial_state(rng), system=system)
            rho.append(_classical_firefighting(robot, xs) if name == "firefighting"
                       else _classical_reach_avoid(robot, xs[:, :2], 27, 3, 30))
    finally:
        system.close()
    good = int(np.sum(np.array(rho) > 0))
    assert good >= 36, f"{name}: {good}/40 positive, robustness min {min(rho):.3f}"
