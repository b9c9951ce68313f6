"""A user's module whose name Python has already imported from another file: two robots in two folders
with a ``plant.py`` each, a ``random.py`` next to the descriptor. Python imports a module once per
process, so the second descriptor's class silently came from the first file (the other robot's
dynamics). It is refused, naming both files; the same code again (a run directory's copy) is fine."""

from __future__ import annotations

import os
import shutil
import sys
from pathlib import Path

import numpy as np
import pytest

from stlctl.robots import plugins
from stlctl.robots import system as system_mod
from stlctl.robots.descriptor import load_robot
from stlctl.robots.errors import DescriptorError

PLANT = """
import numpy as np

class Plant:
    def __init__(self, robot):
        pass
    def reset(self, x0):
        self.x = np.array(x0, dtype=float)
    def step(self, u):
        self.x = self.x {sign} 0.1 * u
        return self.x
"""
DESCRIPTOR = """
system: "{module}:Plant"
dt: 0.1
state: [x]
controls:
  u: {{low: -1, high: 1}}
init: {{low: [0], high: [0]}}
signals:
  x: {{state: [x]}}
"""
MODULE = "qa_plant_shared_name"


@pytest.fixture(autouse=True)
def _clean():
    saved = system_mod.systems()
    sys.modules.pop(MODULE, None)
    yield
    system_mod._SYSTEMS.clear()
    system_mod._SYSTEMS.update(saved)
    sys.modules.pop(MODULE, None)
    plugins._IMPORTED.pop(MODULE, None)


def robot_dir(root: Path, name: str, sign: str, module: str = MODULE, package: bool = False) -> Path:
    d = root / name
    d.mkdir()
    if package:
        (d / module).mkdir()
        (d / module / "__init__.py").write_text(PLANT.format(sign=sign))
    else:
        (d / f"{module}.py").write_text(PLANT.format(sign=sign))
    (d / "robot.yaml").write_text(DESCRIPTOR.format(module=module))
    return d / "robot.yaml"


def one_step(path: Path) -> float:
    system = load_robot(path).make_system()
    system.reset(np.zeros(1))
    return float(system.step(np.ones(1))[0])


@pytest.mark.parametrize("package", [False, True])
def test_a_second_module_of_the_same_name_is_refused(tmp_path: Path, package: bool) -> None:
    a, b = robot_dir(tmp_path, "a", "+", package=package), robot_dir(tmp_path, "b", "-", package=package)
    assert one_step(a) == pytest.approx(0.1)
    with pytest.raises(DescriptorError, match=r"b/qa_plant_shared_name(\.py)? cannot be imported: this process "
                       r"already has a module 'qa_plant_shared_name' \(.*a/qa_plant_shared_name"):
        one_step(b)  # was 0.1: robot a's dynamics
    assert one_step(a) == pytest.approx(0.1)


def test_the_same_code_in_another_folder_is_fine(tmp_path: Path) -> None:
    a = robot_dir(tmp_path, "a", "+")
    copy = tmp_path / "run"
    shutil.copytree(a.parent, copy)  # as a run directory holds the descriptor and the module
    assert one_step(a) == one_step(copy / "robot.yaml") == pytest.approx(0.1)


def test_a_module_named_as_the_standard_librarys_is_refused(tmp_path: Path) -> None:
    path = robot_dir(tmp_path, "a", "+", module="random")
    with pytest.raises(DescriptorError, match=r"random\.py cannot be imported: this process already has a module "
                       r"'random' \(.*random\.py\).*give your module another name"):
        load_robot(path)  # was: module 'random' (/usr/lib/python3.11/random.py) has no attribute 'Plant'


def test_an_edited_module_is_imported_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A module edited on disk after stlctl imported it (a notebook: train, change the dynamics, train
    again): Python imports a module once, so the second run silently stepped the old code while its run
    directory copied the new file."""
    monkeypatch.setattr(sys, "dont_write_bytecode", False)  # as most Pythons: a .pyc beside the module
    path = robot_dir(tmp_path, "a", "+")
    module = path.parent / f"{MODULE}.py"
    assert one_step(path) == one_step(path) == pytest.approx(0.1)   # unchanged: the same class
    before = module.stat()
    module.write_text(PLANT.format(sign="-"))
    os.utime(module, ns=(before.st_atime_ns, before.st_mtime_ns))  # an edit in the same second, of the same size
    assert one_step(path) == pytest.approx(-0.1)                    # was 0.1: the old code
    module.write_text(PLANT.format(sign="("))
    with pytest.raises(DescriptorError, match=f"importing module '{MODULE}' failed: SyntaxError"):
        load_robot(path)


WRONG_RETURNS = """
import numpy as np

class NoReturn:
    def __init__(self, robot):
        pass
    def reset(self, x0):
        self.x = np.array(x0, dtype=float)
    def step(self, u):
        self.x = self.x + 0.1 * u          # forgot the return

class GymReset(NoReturn):
    def reset(self, x0):
        self.x = np.array(x0, dtype=float)
        return self.x, {}

class GymStep(NoReturn):
    def step(self, u):
        self.x = self.x + 0.1 * u
        return self.x, 0.0, False, False, {}
"""


@pytest.mark.parametrize(("cls", "message"), [
    ("NoReturn", "step returned None, not the state (1 number: x); is a return missing?"),  # was: shape ()
    ("GymReset", "reset returned a tuple of 2 items, not the state; its first item is one: return the state alone"),
    ("GymStep", "step returned a tuple of 5 items, not the state; its first item is one: return the state alone"),
])
def test_what_a_wrong_return_was_is_said_in_words(tmp_path: Path, cls: str, message: str) -> None:
    (tmp_path / f"{MODULE}.py").write_text(WRONG_RETURNS)
    (tmp_path / "robot.yaml").write_text(DESCRIPTOR.format(module=MODULE).replace("Plant", cls))
    with pytest.raises(DescriptorError) as exc:
        load_robot(tmp_path / "robot.yaml")
    assert message in str(exc.value)
    assert "inhomogeneous" not in str(exc.value)  # numpy's words for the tuple were the message


def test_one_state_is_one_entry(tmp_path: Path) -> None:
    (tmp_path / f"{MODULE}.py").write_text(PLANT.format(sign="+").replace("return self.x", "return float(self.x[0])"))
    (tmp_path / "robot.yaml").write_text(DESCRIPTOR.format(module=MODULE))
    with pytest.raises(DescriptorError, match=r"step returned shape \(\), but the descriptor's state has 1 entry "):
        load_robot(tmp_path / "robot.yaml")


def test_a_run_directory_gets_the_modules_the_users_module_imports(tmp_path: Path) -> None:
    """``plant.py`` with ``from helpers import GAIN`` beside it: the run directory got plant.py alone, so
    ``stlctl eval RUN`` / ``--resume`` / ``Controller.load`` failed: "No module named 'helpers'"."""
    import subprocess

    from stlctl.robots.plugins import copy_user_modules

    src = tmp_path / "robot"
    src.mkdir()
    (src / "qa_helpers_gain.py").write_text("GAIN = 0.25\n")
    (src / f"{MODULE}.py").write_text(PLANT.format(sign="+").replace("import numpy as np", "import numpy as np\n"
                                      "from qa_helpers_gain import GAIN").replace("0.1 * u", "GAIN * u"))
    (src / "unrelated.py").write_text("raise RuntimeError('not imported, not copied')\n")
    (src / "robot.yaml").write_text(DESCRIPTOR.format(module=MODULE))
    try:
        assert one_step(src / "robot.yaml") == pytest.approx(0.25)
        run = tmp_path / "run"
        run.mkdir()
        shutil.copy(src / "robot.yaml", run / "robot.yaml")
        assert set(copy_user_modules(src / "robot.yaml", run)) == {run / f"{MODULE}.py", run / "qa_helpers_gain.py"}
    finally:
        sys.modules.pop("qa_helpers_gain", None)
    shutil.rmtree(src)  # the user's folder is gone: the run's copies must be enough, in a fresh process
    code = ("import numpy as np; from stlctl.robots.descriptor import load_robot\n"
            f"s = load_robot({str(run / 'robot.yaml')!r}).make_system(); s.reset(np.zeros(1))\n"
            "print(float(s.step(np.ones(1))[0]))")
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0 and float(r.stdout) == pytest.approx(0.25), r.stderr
