"""Users' own systems: ``system: "module:Class"`` next to the descriptor, and ``stlctl.systems`` entry points.

Every test writes a real module and a real descriptor into ``tmp_path`` and loads it through
``load_robot``, the path ``stlctl check`` and ``stlctl train`` take.
"""

from __future__ import annotations

import itertools
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch

from stlctl.errors import UserError
from stlctl.robots import system as system_mod
from stlctl.robots.descriptor import DescriptorError, load_robot
from stlctl.robots.plugins import copy_user_modules
from stlctl.robots.user_system import UserSystemError

_COUNTER = itertools.count()

GOOD = """
import numpy as np
import torch

class Mass:
    seen = []
    def __init__(self, robot):
        self.dt = robot.dt
        self.x = np.zeros(2)
    def reset(self, x0):
        self.x = np.array(x0, dtype=float)
    def step(self, u):
        Mass.seen.append(np.array(u))
        self.x = self.x + self.dt * np.array([self.x[1], u[0]])
        return self.x.copy()
    @staticmethod
    def signal_maps():
        return {"energy": lambda s: 0.5 * s[..., 1] ** 2, "both": (2, lambda s: s * 2.0)}
"""

DESCRIPTOR = """
name: mass
system: "{system}"
dt: 0.5
state: [x, v]
controls:
  a: {{low: -1.0, high: 1.0}}
init: {{low: [0.0, 0.0], high: [0.1, 0.0]}}
signals:
  {signals}
"""


@pytest.fixture(autouse=True)
def _clean_registry():
    """Resolved user systems are registered by name: keep each test's out of the others."""
    saved, mods = system_mod.systems(), set(sys.modules)  # systems(): the built-ins loaded first
    yield
    system_mod._SYSTEMS.clear()
    system_mod._SYSTEMS.update(saved)
    for name in set(sys.modules) - mods:
        if name.startswith("usersys_"):
            del sys.modules[name]


def write(tmp_path: Path, source: str, cls: str = "Mass", signals: str = "x: {state: [x]}") -> Path:
    """A module ``usersys_N.py`` with ``source`` and a descriptor naming ``usersys_N:cls``, side by side."""
    mod = f"usersys_{next(_COUNTER)}"
    (tmp_path / f"{mod}.py").write_text(textwrap.dedent(source))
    path = tmp_path / f"{mod}.yaml"
    path.write_text(DESCRIPTOR.format(system=f"{mod}:{cls}", signals=signals))
    return path


def error_of(path: Path) -> DescriptorError:
    with pytest.raises(DescriptorError) as info:
        load_robot(path)
    assert isinstance(info.value, UserError)
    assert info.value.path == str(path) and info.value.key == "system", str(info.value)
    return info.value


def test_module_next_to_the_descriptor_runs_clipped_and_leaves_sys_path_alone(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD, signals="x: {state: [x]}\n  e: {map: energy}\n  b: {map: both}")
    before = list(sys.path)
    robot = load_robot(path)
    assert sys.path == before
    system = robot.make_system()
    x = system.reset(np.array([0.05, 0.0]))  # the user's reset returns None: the adapter returns x0
    np.testing.assert_allclose(x, [0.05, 0.0])
    x = system.step(np.array([5.0]))  # outside the box: the user's step sees the clipped control
    assert float(type(system.inner).seen[-1][0]) == 1.0
    np.testing.assert_allclose(x, [0.05, 0.5])
    x0 = system.sample_initial_state(np.random.default_rng(1))
    assert x0.shape == (2,) and 0.0 <= x0[0] <= 0.1 and x0[1] == 0.0
    assert robot.signal_dims() == {"x": 1, "e": 1, "b": 2}
    states = torch.tensor([[[0.0, 2.0], [1.0, -1.0]]], dtype=torch.float64, requires_grad=True)
    sig = robot.signals_of(states)
    assert sig["e"].shape == (1, 2, 1) and sig["b"].shape == (1, 2, 2)
    torch.testing.assert_close(sig["e"][0, :, 0], torch.tensor([2.0, 0.5], dtype=torch.float64))
    sig["e"].sum().backward()  # differentiable through the user's map
    assert states.grad is not None and states.grad[0, 0, 1] == 2.0
    with pytest.raises(NotImplementedError, match="cannot render"):
        system.render(tmp_path / "x.png")
    system.close()


def test_reset_may_return_the_state(tmp_path: Path) -> None:
    src = GOOD.replace("self.x = np.array(x0, dtype=float)", "self.x = np.array(x0, dtype=float) + 1.0\n"
                       "        return self.x")
    system = load_robot(write(tmp_path, src)).make_system()
    np.testing.assert_allclose(system.reset(np.array([0.0, 0.0])), [1.0, 1.0])


def test_missing_method(tmp_path: Path) -> None:
    src = "class Mass:\n    def __init__(self, robot): pass\n    def reset(self, x0): pass\n"
    assert "missing method step" in str(error_of(write(tmp_path, src)))


def test_wrong_step_shape(tmp_path: Path) -> None:
    err = error_of(write(tmp_path, GOOD.replace("return self.x.copy()", "return np.zeros(3)")))
    assert "step returned shape (3,)" in str(err) and "2 entries (x, v)" in str(err)


def test_nan_step_at_load_and_while_running(tmp_path: Path) -> None:
    err = error_of(write(tmp_path, GOOD.replace("return self.x.copy()", "return self.x * np.nan")))
    assert "non-finite" in str(err)
    # NaN only after a few steps: the load-time probe passes, the running system says what happened
    src = GOOD.replace("return self.x.copy()", "return self.x * (np.nan if len(Mass.seen) > 3 else 1.0)")
    system = load_robot(write(tmp_path, src)).make_system()
    system.reset(np.zeros(2))
    with pytest.raises(UserSystemError, match="step returned a non-finite state"):
        for _ in range(5):
            system.step(np.zeros(1))


def test_an_exception_while_running_is_the_users_error(tmp_path: Path) -> None:
    """It reached the CLI as a bare RuntimeError: "This is a bug in stlctl" (exit 70)."""
    src = GOOD.replace("Mass.seen.append(np.array(u))", "Mass.seen.append(np.array(u))\n"
                       "        if len(Mass.seen) > 3:\n            raise RuntimeError('motor fault')")
    system = load_robot(write(tmp_path, src)).make_system()
    system.reset(np.zeros(2))
    where = r"step\(u\) failed: RuntimeError: motor fault \(.*usersys_\d+\.py:\d+\)"
    with pytest.raises(UserSystemError, match=where) as info:
        for _ in range(5):
            system.step(np.zeros(1))
    assert isinstance(info.value.__cause__, RuntimeError)  # the original, with its traceback, for the API


def test_the_place_named_is_the_users_line(tmp_path: Path) -> None:
    """Not numpy's frame where the user's bad call failed, nor stlctl's where it called the class."""
    src = GOOD.replace("self.x = np.zeros(2)", "self.x = np.zeros(2)\n        np.linalg.inv(np.zeros((2, 3)))")
    msg = str(error_of(write(tmp_path, src)))
    assert "construction failed: LinAlgError: Last 2 dimensions of the array must be square" in msg
    assert msg.endswith(f".py:{src.splitlines().index('        np.linalg.inv(np.zeros((2, 3)))') + 1})"), msg
    assert "usersys_" in msg.rsplit("(", 1)[1]
    no_arg = GOOD.replace("def __init__(self, robot):", "def __init__(self, robot, extra):")
    msg = str(error_of(write(tmp_path, no_arg)))
    assert msg.endswith("missing 1 required positional argument: 'extra'"), msg


def test_import_error_in_the_users_module_is_one_clear_message(tmp_path: Path) -> None:
    path = write(tmp_path, "import no_such_package_xyz\n")
    msg = str(error_of(path))
    assert f"importing module '{path.stem}' failed" in msg and "No module named 'no_such_package_xyz'" in msg
    assert "Traceback" not in msg


def test_errors_at_import_name_the_place(tmp_path: Path) -> None:
    path = write(tmp_path, "x = 1\ndef f(:\n")
    assert "SyntaxError" in str(error_of(path)) and "line 2" in str(error_of(path))
    path = write(tmp_path, "raise RuntimeError('boom')\n")
    msg = str(error_of(path))
    assert "RuntimeError: boom" in msg and f"{path.stem}.py:1" in msg


def test_no_such_module_attribute_or_system(tmp_path: Path) -> None:
    path = tmp_path / "r.yaml"
    path.write_text(DESCRIPTOR.format(system="nowhere_xyz:Cls", signals="x: {state: [x]}"))
    assert f"no module 'nowhere_xyz' in {tmp_path}" in str(error_of(path))
    assert "has no attribute 'Nope'" in str(error_of(write(tmp_path, GOOD, cls="Nope")))
    assert "not a class" in str(error_of(write(tmp_path, GOOD, cls="np")))
    path.write_text(DESCRIPTOR.format(system="cartpole", signals="x: {state: [x]}"))
    msg = str(error_of(path))
    assert "unknown system 'cartpole'" in msg and "point_mass" in msg and "package.module:ClassName" in msg


def test_constructor_failure_names_the_users_line(tmp_path: Path) -> None:
    src = GOOD.replace("self.dt = robot.dt", "self.dt = robot.params['mass']")
    msg = str(error_of(write(tmp_path, src)))
    assert "construction failed: KeyError: 'mass'" in msg and ".py:" in msg


def test_close_failure_and_sys_exit_are_descriptor_errors(tmp_path: Path) -> None:
    """close() raising after a good probe was a traceback (exit 70); sys.exit() in __init__ ended
    stlctl silently with the user's exit code."""
    closing = GOOD + "    def close(self):\n        raise RuntimeError('port busy')\n"
    msg = str(error_of(write(tmp_path, closing)))
    assert "close() failed: RuntimeError: port busy" in msg and ".py:" in msg
    exiting = GOOD.replace("self.dt = robot.dt", "raise SystemExit(3)")
    assert "construction failed: SystemExit: 3" in str(error_of(write(tmp_path, exiting)))
    both = closing.replace("self.x = np.array(x0, dtype=float)", "raise ValueError('no reset')")
    assert "reset(x0) failed: ValueError: no reset" in str(error_of(write(tmp_path, both)))


def test_render_failures_are_user_errors(tmp_path: Path) -> None:
    """A render() that raises was a bug report (exit 70); one that writes nothing made `robots show`
    print "wrote x.png" for a file that is not there."""
    from stlctl.api.specs import render_scene

    raising = GOOD + "    def render(self, path, regions, width, height):\n        raise RuntimeError('no display')\n"
    with pytest.raises(UserSystemError, match=r"render failed: RuntimeError: no display \(.*usersys_\d+\.py:\d+\)"):
        render_scene(write(tmp_path, raising), tmp_path / "x.png")
    silent = GOOD + "    def render(self, path, regions, width, height):\n        pass\n"
    with pytest.raises(UserSystemError, match="wrote no file at"):
        render_scene(write(tmp_path, silent), tmp_path / "x.png")


def test_bad_signal_maps(tmp_path: Path) -> None:
    bad_shape = GOOD.replace("lambda s: s * 2.0", "lambda s: s[0]")
    msg = str(error_of(write(tmp_path, bad_shape, signals="b: {map: both}")))
    assert "signal map 'both'" in msg and "expected (2, 3, dim)" in msg
    wrong_dim = GOOD.replace('(2, lambda s: s * 2.0)', '(3, lambda s: s * 2.0)')
    assert "declares dim 3 but returns 2" in str(error_of(write(tmp_path, wrong_dim, signals="b: {map: both}")))
    numpy_map = GOOD.replace("lambda s: s * 2.0", "lambda s: np.zeros(3)")
    assert "not a torch tensor" in str(error_of(write(tmp_path, numpy_map, signals="b: {map: both}")))
    # passed the probe, then failed in training's backward pass: "This is a bug in stlctl" (exit 70)
    via_numpy = GOOD.replace("lambda s: s * 2.0", "lambda s: torch.as_tensor(np.sin(s.numpy()))")
    assert "Can't call numpy() on Tensor that requires grad" in str(
        error_of(write(tmp_path, via_numpy, signals="b: {map: both}")))
    only_traces = GOOD.replace("lambda s: s * 2.0", "lambda s: s[:, :, :] * 2.0")  # (B, T, n) only
    assert "maps must take any shape (..., 2)" in str(error_of(write(tmp_path, only_traces, signals="b: {map: both}")))
    detached = GOOD.replace("lambda s: s * 2.0", "lambda s: s.detach() * 2.0")
    assert "is not differentiable in the state" in str(error_of(write(tmp_path, detached, signals="b: {map: both}")))
    with pytest.raises(DescriptorError, match="takes no arguments"):
        load_robot(write(tmp_path, GOOD, signals="b: {map: both, scale: 2}"))


def test_user_check_descriptor_errors_pass_through(tmp_path: Path) -> None:
    src = GOOD + textwrap.dedent("""
        from stlctl.robots.descriptor import DescriptorError
        class Checked(Mass):
            @classmethod
            def check_descriptor(cls, robot):
                raise DescriptorError(robot.path, "params.mass", "must be given")
        """)
    with pytest.raises(DescriptorError) as info:
        load_robot(write(tmp_path, src, cls="Checked"))
    assert info.value.key == "params.mass"
    buggy = src.replace('raise DescriptorError(robot.path, "params.mass", "must be given")', "robot.params['mass']")
    assert "check_descriptor failed: KeyError: 'mass'" in str(error_of(write(tmp_path, buggy, cls="Checked")))


def test_entry_point_from_an_installed_distribution(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    site = tmp_path / "site"
    (site / "mass_plugin-0.1.dist-info").mkdir(parents=True)
    (site / "usersys_ep.py").write_text(textwrap.dedent(GOOD))
    (site / "mass_plugin-0.1.dist-info" / "METADATA").write_text("Metadata-Version: 2.1\nName: mass-plugin\n"
                                                                 "Version: 0.1\n")
    (site / "mass_plugin-0.1.dist-info" / "entry_points.txt").write_text(
        "[stlctl.systems]\nmass_ep = usersys_ep:Mass\nbroken_ep = usersys_ep:Missing\n")
    monkeypatch.syspath_prepend(str(site))
    path = tmp_path / "desc" / "r.yaml"
    path.parent.mkdir()
    path.write_text(DESCRIPTOR.format(system="mass_ep", signals="e: {map: energy}"))
    robot = load_robot(path)  # the module is not next to the descriptor: found via the entry point
    assert robot.system == "mass_ep" and robot.signal_dims() == {"e": 1}
    system = robot.make_system()
    np.testing.assert_allclose(system.step(np.array([1.0])), [0.0, 0.5])
    path.write_text(DESCRIPTOR.format(system="broken_ep", signals="x: {state: [x]}"))
    msg = str(error_of(path))
    assert "entry point 'broken_ep' (usersys_ep:Missing)" in msg and "cannot be loaded" in msg


def test_a_run_directory_gets_a_copy_of_the_users_module(tmp_path: Path) -> None:
    path = write(tmp_path, GOOD)
    run = tmp_path / "run"
    run.mkdir()
    (run / "robot.yaml").write_text(path.read_text())
    assert copy_user_modules(path, run) == [run / f"{path.stem}.py"]
    sys.modules.pop(path.stem, None)  # a fresh process: the copy next to the run's robot.yaml is found
    (tmp_path / f"{path.stem}.py").unlink()
    assert load_robot(run / "robot.yaml").make_system().reset(np.zeros(2)).shape == (2,)
    pkg = tmp_path / "pkgsys_x"
    (pkg / "__pycache__").mkdir(parents=True)
    (pkg / "__init__.py").write_text(textwrap.dedent(GOOD))
    (pkg / "__pycache__" / "junk.pyc").write_bytes(b"x")
    desc = tmp_path / "p.yaml"
    desc.write_text(DESCRIPTOR.format(system="pkgsys_x.sub:Mass", signals="x: {state: [x]}"))
    assert copy_user_modules(desc, run) == [run / "pkgsys_x"]
    assert (run / "pkgsys_x" / "__init__.py").exists() and not (run / "pkgsys_x" / "__pycache__").exists()
    desc.write_text(DESCRIPTOR.format(system="point_mass", signals="x: {state: [x]}"))
    assert copy_user_modules(desc, run) == []
    desc.write_text(DESCRIPTOR.format(system="installed_elsewhere:Cls", signals="x: {state: [x]}"))
    assert copy_user_modules(desc, run) == []
