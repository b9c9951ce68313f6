"""A user's module edited on disk after stlctl imported it (a notebook: train, change the dynamics,
train again). Python imports a module once, so the second run silently stepped the old code while
its run directory copied the new file: the recorded code was not what had produced the data."""

from __future__ import annotations

import os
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
        self.x = self.x + {gain} * np.asarray(u, dtype=float)
        return self.x
"""
DESCRIPTOR = """
system: "qa_plant_edited:Plant"
dt: 0.1
state: [x]
controls:
  u: {low: -1, high: 1}
init: {low: [0], high: [0]}
signals:
  x: {state: [x]}
"""


@pytest.fixture(autouse=True)
def _clean():
    saved = system_mod.systems()
    yield
    system_mod._SYSTEMS.clear()
    system_mod._SYSTEMS.update(saved)
    sys.modules.pop("qa_plant_edited", None)
    plugins._IMPORTED.pop("qa_plant_edited", None)


def _one_step(descriptor: Path) -> float:
    system = load_robot(descriptor).make_system()
    system.reset(np.zeros(1))
    return float(system.step(np.ones(1))[0])


def test_an_edited_module_is_imported_again(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setattr(sys, "dont_write_bytecode", False)  # as most Pythons: a .pyc beside the module
    module = tmp_path / "qa_plant_edited.py"
    module.write_text(PLANT.format(gain=0.1))
    (tmp_path / "robot.yaml").write_text(DESCRIPTOR)
    assert _one_step(tmp_path / "robot.yaml") == pytest.approx(0.1)
    assert _one_step(tmp_path / "robot.yaml") == pytest.approx(0.1)   # unchanged: the same class
    before = module.stat()
    module.write_text(PLANT.format(gain=0.5))
    os.utime(module, ns=(before.st_atime_ns, before.st_mtime_ns))  # an edit in the same second, of the same size
    assert _one_step(tmp_path / "robot.yaml") == pytest.approx(0.5)   # was 0.1: the old code
    module.write_text(PLANT.format(gain="("))
    with pytest.raises(DescriptorError, match="importing module 'qa_plant_edited' failed: SyntaxError"):
        load_robot(tmp_path / "robot.yaml")
