"""Users' own systems written the ways users write them (qa_robots): each variant is a real module
and descriptor in ``tmp_path``, loaded through ``load_robot`` as ``stlctl check`` and ``train`` do."""

from __future__ import annotations

import itertools
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

from stlctl.loop.episode import run_episode
from stlctl.robots import system as system_mod
from stlctl.robots.descriptor import load_robot

_COUNTER = itertools.count()
DESCRIPTOR = """
system: "{system}"
dt: 0.1
state: [p, v]
controls:
  a: {{low: -1.0, high: 1.0}}
init: {{low: [0.0, 0.0], high: [0.0, 0.0]}}
signals:
  p: {{state: [p]}}
"""
IN_PLACE = """
import numpy as np

class DoubleIntegrator:
    def __init__(self, robot):
        self.dt = robot.dt
        self.x = np.zeros(2)
    def reset(self, x0):
        self.x[:] = x0
        return self.x
    def step(self, u):
        self.x[0] += self.dt * self.x[1]
        self.x[1] += self.dt * u[0]
        return self.x
"""


@pytest.fixture(autouse=True)
def _clean_registry():
    saved, mods = system_mod.systems(), set(sys.modules)
    yield
    system_mod._SYSTEMS.clear()
    system_mod._SYSTEMS.update(saved)
    for name in set(sys.modules) - mods:
        if name.startswith("uservar_"):
            del sys.modules[name]


def write(tmp_path: Path, source: str, cls: str) -> Path:
    mod = f"uservar_{next(_COUNTER)}"
    (tmp_path / f"{mod}.py").write_text(textwrap.dedent(source))
    path = tmp_path / f"{mod}.yaml"
    path.write_text(DESCRIPTOR.format(system=f"{mod}:{cls}"))
    return path


class _Push:
    last_info: dict = {}

    def reset(self) -> None: ...

    def act(self, x: np.ndarray) -> np.ndarray:
        return np.array([1.0])


def test_a_state_updated_in_place_and_returned_is_copied(tmp_path):
    """``self.x[...] += ...; return self.x``: every recorded state was the same array, the last one
    (a run of constant states in the data, the gym trace and its robustness)."""
    robot = load_robot(write(tmp_path, IN_PLACE, "DoubleIntegrator"))
    system = robot.make_system()
    ep = run_episode(system, np.zeros(2), 3, _Push())
    assert np.allclose(ep.states[:, 1], [0.0, 0.1, 0.2, 0.3]), ep.states
    assert np.allclose(ep.states[:, 0], [0.0, 0.0, 0.01, 0.03]), ep.states


def test_the_gym_trace_of_an_in_place_system(tmp_path):
    pytest.importorskip("gymnasium")
    import stlctl.gym

    robot = write(tmp_path, IN_PLACE, "DoubleIntegrator")
    env = stlctl.gym.make("task = F[0, 3] (p <= 0.005)", robot)  # holds at the start only
    obs0, _ = env.reset(options={"x0": [0.0, 0.0]})
    for _ in range(3):
        _, reward, done, _, info = env.step([1.0])
    assert obs0.tolist() == [0.0, 0.0]
    assert done and info["satisfied"] and reward == pytest.approx(0.005)


@pytest.mark.parametrize("form", ["{mod}.py", "./{mod}.py", "sub/{mod}.py"])
def test_a_file_path_as_system_says_which_module_name_to_write(tmp_path, form):
    """``system: "two_link.py:TwoLinkArm"`` (a file, as one would write it) said "no module 'two_link.py'"."""
    from stlctl.robots.descriptor import DescriptorError

    (tmp_path / "sub").mkdir()
    path = write(tmp_path, IN_PLACE, "DoubleIntegrator")
    mod = path.stem
    path.write_text(path.read_text().replace(f'"{mod}:', f'"{form.format(mod=mod)}:'))
    with pytest.raises(DescriptorError) as info:
        load_robot(path)
    want = f"'sub.{mod}:DoubleIntegrator'" if form.startswith("sub/") else f"'{mod}:DoubleIntegrator'"
    assert "system:" in str(info.value) and f"name the module instead: {want}" in str(info.value)


GREY = IN_PLACE + """
    def render(self, path, regions, width, height):
        from PIL import Image
        Image.fromarray(np.full((height, width), 200, dtype=np.uint8), "L").convert("{mode}").save(path)
"""


@pytest.mark.parametrize("mode", ["L", "LA"])
def test_gym_frames_of_a_grey_render_are_rgb(tmp_path, mode):
    """A user's render that writes a grey PNG gave (H, 3) or (H, W, 2) "frames" from the gym bridge."""
    pytest.importorskip("gymnasium")
    import stlctl.gym

    env = stlctl.gym.make("task = F[0, 3] (p >= 0)", write(tmp_path, GREY.replace("{mode}", mode), "DoubleIntegrator"),
                          render_mode="rgb_array", size=(40, 30))
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (30, 40, 3) and frame.dtype == np.uint8 and int(frame[0, 0, 0]) == 200


CHATTY = """
import numpy as np
print("module imported")

class Chatty:
    def __init__(self, robot):
        print("constructed")
        self.dt, self.x = robot.dt, np.zeros(2)
    def reset(self, x0):
        print("reset", x0)
        self.x = np.array(x0, dtype=float)
    def step(self, u):
        print("step", u)
        self.x = self.x + self.dt * np.array([self.x[1], u[0]])
        return self.x.copy()
    @staticmethod
    def signal_maps():
        print("maps")
        return {"twice": lambda s: 2.0 * s[..., :1]}
"""


def test_what_a_user_system_prints_stays_off_stdout_with_json(tmp_path):
    """``--json`` prints one JSON document on stdout; a user module that prints (at import, in
    ``__init__``, ``reset``, ``step``) put its lines before it and broke it. They go to stderr."""
    import json
    import os
    import subprocess

    path = write(tmp_path, CHATTY, "Chatty")
    (tmp_path / "s.stl").write_text("task = F[0, 3] (p >= 0)\n")
    res = subprocess.run([sys.executable, "-m", "stlctl", "check", "s.stl", "--robot", path.name, "--json"],
                         cwd=tmp_path, capture_output=True, text=True, timeout=120,
                         env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["horizon"] == 3
    assert "module imported" in res.stderr and "constructed" in res.stderr and "step" in res.stderr


MATMUL = IN_PLACE + """
    @staticmethod
    def signal_maps():
        import torch
        pick = torch.as_tensor(np.array([[1.0], [0.0]]))      # float64, as numpy makes it
        return {"pm": lambda s: s @ pick, "shift": lambda s: s[..., :1] + torch.as_tensor(np.array([0.5]))}
"""
TINY = ["--cycles", "1", "--set", "n_init_runs=4", "--set", "runs_per_cycle=1", "--set", "eval_episodes=1",
        "--set", "model.max_epochs=3", "--set", "policy.layers=1", "--set", "policy.width=8",
        "--set", "improve.n_rollouts=8", "--set", "improve.max_iterations=2", "--set", "improve.min_iterations=1",
        "--set", "improve.val_size=8", "--set", "improve.val_every=1", "--set", "eval_overlap=false"]


def test_a_signal_map_with_float64_constants_trains(tmp_path, monkeypatch):
    """``s @ torch.as_tensor(np_matrix)`` works on the float64 states of the load-time probe and failed
    on policy training's float32 ones: "expected m1 and m2 to have the same dtype", exit 70 (qa_robots).
    Such a map now runs in float64; every user map's result has the states' dtype."""
    import torch
    from typer.testing import CliRunner

    from stlctl.cli import app

    path = write(tmp_path, MATMUL, "DoubleIntegrator")
    path.write_text(path.read_text().replace("p: {state: [p]}", "pm: {map: pm}\n  shift: {map: shift}"))
    robot = load_robot(path)
    s = torch.tensor([[0.25, 1.0]], dtype=torch.float32, requires_grad=True)
    for name, want in (("pm", 0.25), ("shift", 0.75)):
        y = robot.signals[name].fn(s)
        assert y.dtype == torch.float32 and y.shape == (1, 1) and float(y.detach()) == pytest.approx(want)
        (g,) = torch.autograd.grad(y.sum(), s)
        assert g.tolist() == [[1.0, 0.0]]
    (tmp_path / "s.stl").write_text("task = F[0, 5] (pm >= 0.01)\nsafety = G[0, 5] (shift <= 3)\n")
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(app, ["train", "s.stl", "--robot", path.name, "--run", "run", *TINY])
    assert res.exit_code == 0, res.output


TORCH_GRAD = """
import torch

class TorchSim:
    def __init__(self, robot):
        self.dt, self.gain = robot.dt, torch.tensor(1.0, requires_grad=True)   # a learnable parameter
        self.x = torch.zeros(2, dtype=torch.float64)
    def reset(self, x0):
        self.x = torch.as_tensor(x0, dtype=torch.float64)
        return self.x
    def step(self, u):
        a = self.gain * float(u[0])
        self.x = self.x + self.dt * torch.stack([self.x[1], a.to(torch.float64)])
        return self.x
"""
COMPLEX = IN_PLACE.replace("        return self.x\n", "        return self.x + 0j\n")


def test_a_torch_state_that_requires_grad_is_taken_by_value(tmp_path):
    """A torch simulation returning its state tensor (requiring grad through a parameter): numpy refused
    it with a RuntimeError the adapter did not catch (exit 70 while training)."""
    robot = load_robot(write(tmp_path, TORCH_GRAD, "TorchSim"))
    ep = run_episode(robot.make_system(), np.zeros(2), 3, _Push())
    assert np.allclose(ep.states[:, 1], [0.0, 0.1, 0.2, 0.3])


def test_a_complex_state_is_refused(tmp_path):
    """``np.array(complex_array, dtype=float)`` drops the imaginary part without a word."""
    from stlctl.robots.descriptor import DescriptorError

    with pytest.raises(DescriptorError, match="complex"):
        load_robot(write(tmp_path, COMPLEX, "DoubleIntegrator"))


def test_gym_takes_a_torch_action_that_requires_grad(tmp_path):
    """An RL loop's ``env.step(policy(obs))`` with the policy's output still attached to its graph: a
    RuntimeError from numpy (``Controller.act`` already took such a state)."""
    pytest.importorskip("gymnasium")
    import torch

    import stlctl.gym

    env = stlctl.gym.make("task = F[0, 3] (p >= 0)", write(tmp_path, IN_PLACE, "DoubleIntegrator"))
    env.reset(options={"x0": torch.zeros(2, requires_grad=True)})
    obs = env.step(torch.tensor([1.0], requires_grad=True) * 0.5)[0]
    assert obs.tolist() == [0.0, pytest.approx(0.05)]


KEYS = IN_PLACE.replace("class DoubleIntegrator:\n", '''class DoubleIntegrator:
    descriptor_keys = ("mass",)

    @classmethod
    def validate_extra(cls, ctx):
        return {"mass": float(ctx.extra.get("mass", 1.0))}
''')


def test_a_user_class_with_its_own_top_level_keys(tmp_path):
    """``descriptor_keys`` + ``validate_extra``: the value is in ``robot.extra``; a value the user's code
    cannot convert was a ValueError traceback (exit 70), now an error on ``system`` naming the line."""
    from stlctl.robots.descriptor import DescriptorError

    path = write(tmp_path, KEYS, "DoubleIntegrator")
    path.write_text(path.read_text() + "mass: 2.5\n")
    assert load_robot(path).extra == {"mass": 2.5}
    path.write_text(path.read_text().replace("mass: 2.5", "mass: heavy"))
    with pytest.raises(DescriptorError) as info:
        load_robot(path)
    assert "system:" in str(info.value) and "validate_extra failed: ValueError" in str(info.value)
    assert f"{path.stem}.py:" in str(info.value)


def test_descriptor_keys_given_as_one_text(tmp_path):
    """``descriptor_keys = ("mass")`` is the text "mass": its letters were the known keys."""
    source = KEYS.replace('descriptor_keys = ("mass",)', 'descriptor_keys = ("mass")')
    path = write(tmp_path, source, "DoubleIntegrator")
    path.write_text(path.read_text() + "mass: 2.5\n")
    assert load_robot(path).extra == {"mass": 2.5}


NAN_MAP = IN_PLACE + """
    @staticmethod
    def signal_maps():
        import torch
        return {"root": lambda s: torch.sqrt(0.0004 - s[..., :1] ** 2)}      # NaN where |p| > 0.02
"""


def test_a_signal_map_that_is_nan_where_the_robot_goes_is_named(tmp_path, monkeypatch):
    """A map finite at the initial states (the load-time probe) but NaN further out made every policy
    step non-finite: training skipped them all, printed "objective nan" and went on with the untrained
    policy, exit 0 (qa_robots). It is now one error naming the descriptor key, the map and a state."""
    from typer.testing import CliRunner

    from stlctl.cli import app

    path = write(tmp_path, NAN_MAP, "DoubleIntegrator")
    path.write_text(path.read_text().replace("p: {state: [p]}", "p: {state: [p]}\n  r: {map: root}"))
    (tmp_path / "s.stl").write_text("task = F[0, 5] (p >= 0.5) and G[0, 5] (r >= -1)\n")
    monkeypatch.chdir(tmp_path)
    tiny = [a.replace("max_iterations=2", "max_iterations=30") for a in TINY]
    res = CliRunner().invoke(app, ["train", "s.stl", "--robot", path.name, "--run", "run", *tiny])
    assert res.exit_code == 1, res.output
    assert f"{path.name}: signals.r: map root is NaN at the state [" in res.output
    assert "Traceback" not in res.output


def test_states_of_a_diverged_model_are_skipped_not_blamed_on_the_signals():
    """Only modest, finite states blame the signals: a model that diverged (|x| > 1e6) overflows even
    a sound map, and its steps are skipped as before."""
    import torch

    from stlctl.learn.improve import _refuse_nonfinite_signals
    from stlctl.robots.errors import DescriptorError

    class Robot:
        path, signals = "r.yaml", {}

    states = torch.tensor([[[0.0, 0.0], [3e7, 1.0]]])
    overflow = {"d": (states ** 20).sum(-1, keepdim=True)}              # inf in float32
    _refuse_nonfinite_signals(Robot(), states, overflow)                 # no error: the model's fault
    small = torch.tensor([[[0.0, 0.0], [3.0, 1.0]]])
    with pytest.raises(DescriptorError, match=r"r.yaml: signals.d: is infinite at the state \[3.0, 1.0\] \(step 1 "):
        _refuse_nonfinite_signals(Robot(), small, {"d": torch.tensor([[[0.0], [torch.inf]]])})
