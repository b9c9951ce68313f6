"""The Gymnasium bridge: check_env on every shipped robot, rewards against an independent robustness
computation, the info flags on runs that satisfy and violate the spec, seeding, options, errors."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

gymnasium = pytest.importorskip("gymnasium")
from gymnasium.utils.env_checker import check_env  # noqa: E402

from stlctl import gym as stl_gym  # noqa: E402
from stlctl.errors import UserError  # noqa: E402
from stlctl.robots.descriptor import list_descriptors, load_robot  # noqa: E402
from stlctl.spec import SpecError, load_spec  # noqa: E402
from stlctl.spec.robustness import compile_formula  # noqa: E402

# By design (module doc of stlctl.gym): no state bounds, and the action box is the descriptor's.
pytestmark = [pytest.mark.filterwarnings("ignore:.*Box observation space (minimum|maximum) value"),
              pytest.mark.filterwarnings("ignore:.*symmetric and normalized space")]
ROOT = Path(__file__).resolve().parents[1]
SPECS = sorted((ROOT / "stlctl" / "resources" / "specs").glob("*.stl"))
EXAMPLE = ROOT / "docs" / "examples" / "two_link"
PM_SPEC = ROOT / "specs" / "point_mass_reach.stl"


def shipped_spec(robot: str) -> Path:
    """A packaged spec written for ``robot``: those named after it first, else any that checks against it."""
    rob = load_robot(robot)
    ordered = sorted(SPECS, key=lambda p: not p.stem.startswith(robot))
    for path in ordered:
        try:
            load_spec(path, rob)
            return path
        except SpecError:
            continue
    raise AssertionError(f"no packaged spec checks against robot {robot}")


def robustness_of(spec, robot, states: np.ndarray, which: str = "formula") -> np.ndarray:  # noqa: ANN001
    """Classical robustness of the spec's formula (or safety) on whole traces ``(B, T+1, n)``."""
    rho = compile_formula(spec.formula if which == "formula" else spec.safety, "classical")
    with torch.no_grad():
        return rho(robot.signals_of(torch.as_tensor(states, dtype=torch.float64))).numpy()


def run(env, actions, **reset) -> tuple[list[float], dict, np.ndarray]:  # noqa: ANN001
    obs, _ = env.reset(**reset)
    rewards, trace = [], [np.asarray(env._trace[0])]
    for t in range(env.steps):
        obs, r, term, trunc, info = env.step(actions(obs, t))
        rewards.append(r)
        trace.append(np.asarray(env._trace[-1]))
        assert term == (t == env.steps - 1) and not trunc
    return rewards, info, np.stack(trace)


@pytest.mark.parametrize("robot", [p.stem for p in list_descriptors()])
def test_check_env_passes_on_every_shipped_robot(robot: str) -> None:
    env = stl_gym.make(shipped_spec(robot), robot)
    try:
        check_env(env, skip_render_check=True)
        rob = env.robot
        assert env.observation_space.shape == (rob.n_state,)
        np.testing.assert_allclose(env.action_space.low, rob.u_low, rtol=1e-6)
        np.testing.assert_allclose(env.action_space.high, rob.u_high, rtol=1e-6)
        assert env.steps == env.stl_spec.horizon
    finally:
        env.close()


def test_terminal_reward_is_the_classical_robustness_of_the_run() -> None:
    env = stl_gym.make(PM_SPEC, "point_mass")
    rng = np.random.default_rng(0)
    rewards, info, trace = run(env, lambda obs, t: rng.uniform(-1, 1, 2), seed=3)
    assert rewards[:-1] == [0.0] * (env.steps - 1)
    rho = robustness_of(env.stl_spec, env.robot, trace[None])[0]
    safe = robustness_of(env.stl_spec, env.robot, trace[None], "safety")[0]
    assert rewards[-1] == pytest.approx(rho) and info["robustness"] == pytest.approx(rho)
    assert info["safety_robustness"] == pytest.approx(safe)
    assert info["satisfied"] == (rho > 0) and info["unsafe"] == (safe < 0)


def test_dense_rewards_are_differences_of_held_prefix_robustness() -> None:
    env = stl_gym.make(PM_SPEC, "point_mass", reward="dense")
    rng = np.random.default_rng(1)
    rewards, info, trace = run(env, lambda obs, t: rng.uniform(-1, 1, 2), seed=5)
    held = [np.concatenate([trace[: k + 1], np.repeat(trace[k:k + 1], env.steps - k, axis=0)])
            for k in range(env.steps + 1)]
    rho = robustness_of(env.stl_spec, env.robot, np.stack(held))
    np.testing.assert_allclose(rewards, np.diff(rho), atol=1e-9)
    assert sum(rewards) == pytest.approx(info["robustness"] - rho[0])
    assert info["robustness"] == pytest.approx(rho[-1])
    assert len(set(np.round(rewards, 9))) > 2  # dense: not zero until the end


def test_satisfied_and_unsafe_flags() -> None:
    env = stl_gym.make(PM_SPEC, "point_mass")
    _, info, _ = run(env, lambda obs, t: np.zeros(2), options={"x0": [1.2, 0.0, 0.0, 0.0]})  # rests in goal
    assert info["satisfied"] and not info["unsafe"] and info["robustness"] > 0
    _, info, _ = run(env, lambda obs, t: np.array([1.0, 0.0]), options={"x0": [-1.4, 0.0, 0.0, 0.0]})
    assert info["unsafe"] and not info["satisfied"]  # straight east through the obstacle disc
    env.close()


def test_reset_samples_the_initial_distribution_with_the_seed() -> None:
    env = stl_gym.make(PM_SPEC, "point_mass")
    a, _ = env.reset(seed=7)
    b, _ = env.reset(seed=7)
    c, _ = env.reset(seed=8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    lo, hi = env.robot.init["low"], env.robot.init["high"]
    starts = np.array([env.reset()[0] for _ in range(50)])
    assert np.all(starts >= np.float32(lo) - 1e-6) and np.all(starts <= np.float32(hi) + 1e-6)
    assert starts[:, 0].std() > 0.05  # spread over the box, not one point


def test_spec_text_and_options() -> None:
    text = "region goal = ball([1.2, 0.0], 0.3)\ntask = F[0, 2s] (p in goal)\n"
    env = stl_gym.make(text, "point_mass", steps=12, dtype=np.float64)
    assert env.stl_spec.horizon == 8 and env.steps == 12 and env.observation_space.dtype == np.float64
    check_env(env, skip_render_check=True)
    _, info, _ = run(env, lambda obs, t: np.zeros(2), options={"x0": [1.2, 0.1, 0.0, 0.0]})
    assert info["satisfied"] and info["safety_robustness"] == float("inf") and not info["unsafe"]
    with pytest.raises(UserError, match="shorter than the spec's horizon"):
        stl_gym.make(text, "point_mass", steps=3)
    with pytest.raises(UserError, match="reward must be one of terminal, dense"):
        stl_gym.make(text, "point_mass", reward="sparse")
    with pytest.raises(UserError, match="must have 4 entries"):
        env.reset(options={"x0": [0.0, 0.0]})
    # wrong arguments are one clear UserError, not numpy's TypeError / ValueError (or no error)
    for bad in ({"steps": "ten"}, {"steps": 12.5}, {"dtype": "banana"}, {"dtype": np.int32}):
        with pytest.raises(UserError, match="steps must be a whole number|dtype must be a floating-point"):
            stl_gym.make(text, "point_mass", **bad)
    for x0 in ("abc", [np.nan, 0.0, 0.0, 0.0]):
        with pytest.raises(UserError, match=r"options\['x0'\] must have 4 entries"):
            env.reset(options={"x0": x0})
    env.reset(seed=0)
    for action in ("go", np.zeros(3), np.full(2, np.nan)):
        with pytest.raises(UserError, match="the action must have 2 entries"):
            env.step(action)
    with pytest.raises(SpecError):
        stl_gym.make("task = F[0, 2s] (q in goal)", "point_mass")
    by_name = stl_gym.make("point_mass_reach", "point_mass")  # a packaged spec, by name
    assert by_name.stl_spec.horizon == 20 and by_name.stl_spec.safety is not None


def test_rgb_array_render_and_a_system_that_cannot_draw() -> None:
    env = stl_gym.make(ROOT / "specs" / "reach_avoid.stl", "unicycle", render_mode="rgb_array", size=(96, 72))
    env.reset(seed=0)
    img = env.render()
    assert img.shape == (72, 96, 3) and img.dtype == np.uint8 and img.std() > 0
    env.close()
    env = stl_gym.make(PM_SPEC, "point_mass", render_mode="rgb_array")
    env.reset(seed=0)
    with pytest.raises(UserError, match="cannot render"):
        env.render()


def test_render_fps_is_one_frame_per_control_period() -> None:
    """RecordVideo writes at metadata["render_fps"] (30 without it: a 3 Hz robot's video 10x too fast);
    check_env warned "No render fps was declared"."""
    env = stl_gym.make(ROOT / "specs" / "reach_avoid.stl", "unicycle", render_mode="rgb_array", size=(48, 36))
    assert env.metadata["render_fps"] == pytest.approx(1 / float(env.robot.dt)) == pytest.approx(3.0)
    assert "render_fps" not in stl_gym.STLEnv.metadata  # per robot, not one rate for all
    import warnings

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(env)
    assert not [w for w in caught if "render fps" in str(w.message)]
    env.close()


@pytest.mark.parametrize("size", [(0, 0), (-5, 10), "big", (64,), (64.0, 48), (True, 48), (64, 10**5)])
def test_a_frame_size_that_cannot_be_drawn_is_refused_at_make(size) -> None:  # noqa: ANN001
    """(0, 0) was a ZeroDivisionError at the first render; "big" was accepted until then."""
    with pytest.raises(UserError, match=r"stlctl.gym: size must be \(width, height\) in pixels, 16 to 8192"):
        stl_gym.make(PM_SPEC, "point_mass", render_mode="rgb_array", size=size)


def test_a_users_own_system_is_an_env_too() -> None:
    env = stl_gym.make(EXAMPLE / "two_link_reach.stl", EXAMPLE / "two_link.yaml", reward="dense")
    check_env(env, skip_render_check=True)
    assert env.observation_space.shape == (4,) and env.steps == 35


def test_gymnasium_make_by_id() -> None:
    env = gymnasium.make("stlctl.gym:stlctl/STL-v0", spec=str(PM_SPEC), robot="point_mass", reward="dense")
    assert isinstance(env.unwrapped, stl_gym.STLEnv) and env.unwrapped.reward_kind == "dense"
    obs, _ = env.reset(seed=0)
    assert obs.shape == (4,)
    env.close()


def test_missing_gymnasium_is_a_clear_user_error() -> None:
    code = ("import sys; sys.modules['gymnasium'] = None\n"
            "import stlctl.gym as g\nfrom stlctl.errors import UserError\n"
            "try:\n    g.make('specs/point_mass_reach.stl', 'point_mass')\n"
            "except UserError as e:\n    print('USERERROR', e)\n")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "USERERROR stlctl.gym needs the gymnasium package: pip install 'stlctl[gym]'" in out.stdout
