"""Descriptor keys that were accepted and then ignored or misread: each is now one error naming the
file and the key (stlctl check / train exit 1). Found by writing descriptors for pybullet_data's arms."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import pytest
import yaml

import stlctl
from stlctl.robots.descriptor import DescriptorError, load_robot
from stlctl.robots.signals import SPEC_KEYWORDS
from stlctl.spec import SpecError

POINT_MASS: dict[str, Any] = {
    "system": "point_mass", "dt": 0.25, "state": ["px", "py", "vx", "vy"],
    "controls": {"ax": {"low": -1.0, "high": 1.0}, "ay": {"low": -1.0, "high": 1.0}},
    "init": {"low": [0, 0, 0, 0], "high": [1, 1, 0, 0]},
    "signals": {"p": {"state": ["px", "py"]}},
}
FLEET: dict[str, Any] = {
    "system": "fleet", "dt": "1/3", "substeps": 40, "state": ["px", "py", "s", "c"],
    "controls": {"v": {"low": 0.0, "high": 0.75}, "omega": {"low": -1.5, "high": 1.5}},
    "init": {"robots": [{"region": "start", "heading_deg": [-30, 30]}]},
    "signals": {"p": {"state": ["px", "py"]}},
    "structure": {"sincos": [[2, 3]]},
    "scene": {"arena": {"lo": [0, 0], "hi": [4, 3]}, "regions": {"start": {"lo": [0.5, 0.5], "hi": [1, 1]}}},
}
ARM: dict[str, Any] = {  # a planar two-joint arm shipped with pybullet
    "system": "urdf", "urdf": "pybullet_data:TwoJointRobot_w_fixedJoints.urdf", "dt": 0.1, "substeps": 20,
    "state": ["q1", "q2", "dq1", "dq2"],
    "controls": {"u1": {"low": -1, "high": 1}, "u2": {"low": -1, "high": 1}},
    "init": {"low": [-0.1, -0.1, 0, 0], "high": [0.1, 0.1, 0, 0]},
    "signals": {"p": {"map": "link_position", "link": "link_2"}, "q": {"slice": [0, 2]}},
}


def _edit(source: dict[str, Any], /, **changes: Any) -> dict[str, Any]:
    """A deep copy of ``source`` with dotted keys (``a__b`` for ``a.b``) set."""
    data = copy.deepcopy(source)
    for dotted, value in changes.items():
        *parents, last = dotted.split("__")
        node = data
        for key in parents:
            node = node[key]
        node[last] = value
    return data


def _error(tmp_path: Path, data: dict[str, Any]) -> str:
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    with pytest.raises(DescriptorError) as info:
        load_robot(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message, message
    return message


def test_the_bases_load(tmp_path):
    for i, data in enumerate((POINT_MASS, FLEET, ARM)):
        path = tmp_path / f"r{i}.yaml"
        path.write_text(yaml.safe_dump(data))
        load_robot(path)


@pytest.mark.parametrize("base, changes, expected", [
    # a typo in a control's box was ignored, the box kept its other bound
    (POINT_MASS, {"controls__ax": {"low": -1, "high": 1, "hi": 3}}, "controls.ax.hi: unknown key (known: low, high)"),
    # a box so wide that high - low overflows: exploration's half-width was inf, every transition NaN
    (POINT_MASS, {"controls__ax": {"low": -1e308, "high": 1e308}}, "controls.ax: the box [-1e+308, 1e+308] is too"),
    # a signal of no component: 'p is a scalar' in every spec
    (POINT_MASS, {"signals__p": {"state": []}}, "signals.p.state: expected a non-empty list of state names"),
    # keys beside state/slice were ignored (only a map takes arguments)
    (POINT_MASS, {"signals__p": {"state": ["px"], "offset": [0, 1]}}, "signals.p.offset: unknown key for a {state"),
    (POINT_MASS, {"signals__p": {"slice": [0, 2], "link": "x"}}, "signals.p.link: unknown key for a {slice"),
    # YAML booleans are ints to Python: [false, true] was the slice [0, 1]
    (POINT_MASS, {"signals__p": {"slice": [False, True]}}, "signals.p.slice: expected [start, stop]"),
    (POINT_MASS, {"name": ""}, "name: expected a non-empty text"),
    (POINT_MASS, {"init__mean": [0, 0, 0, 0]}, "init.mean: unknown key for system point_mass"),
    (FLEET, {"init__low": [0, 0, 0, 0]}, "init.low: unknown key for a fleet (known: robots, min_separation)"),
    (FLEET, {"init__robots": [{"region": "start", "heading": [-30, 30]}]},
     "init.robots[0].heading: unknown key (known: region, box, heading_deg)"),
    (FLEET, {"scene__region": {}}, "scene.region: unknown scene key (known: arena, regions)"),
    # the model would have put the position (px, py) on the unit circle
    (FLEET, {"structure": {"sincos": [[0, 1]]}}, "structure.sincos[0]: [0, 1] is not a robot's (sin, cos) pair"),
    (ARM, {"init__mean": [0, 0, 0, 0]}, "init.mean: unknown key for system urdf (known: low, high)"),
    (ARM, {"structure": {"sincos": [[0, 1]]}}, "structure.sincos: an arm's state is joint positions and velocities"),
    (ARM, {"signals__p": {"map": "link_position"}}, "signals.p: bad arguments for map 'link_position': missing `link`"),
    # without `joints:`, the count alone did not say which joints were meant
    (_edit(ARM, urdf="pybullet_data:franka_panda/panda.urdf"), {},
     "without `joints:` every movable joint of panda.urdf is controlled: panda_joint1, panda_joint2"),
    # these named only `base` / `scene.camera`, not the misspelt key
    (ARM, {"base": {"positon": [0, 0, 1]}}, "base.positon: unknown key (known: position, rpy)"),
    (ARM, {"scene": {"camera": {"fov": 40}}}, "scene.camera.fov: unknown key (known: target, distance, yaw, pitch)"),
])
def test_ignored_or_misread_keys_are_errors(tmp_path, base, changes, expected):
    assert expected in _error(tmp_path, _edit(base, **changes))


@pytest.mark.parametrize("name", SPEC_KEYWORDS)
def test_a_signal_named_as_a_keyword_is_an_error(tmp_path, name):
    """A signal called `F`, `in` or `true` loaded, and no spec could ever mention it."""
    msg = _error(tmp_path, _edit(POINT_MASS, signals={name: {"state": ["px"]}, "p": {"state": ["px", "py"]}}))
    assert f"signals.{name}: {name!r} is a keyword of the spec language" in msg
    with pytest.raises(SpecError):  # the list agrees with the grammar: the parser does not take it as a name
        stlctl.load_spec(f"task = G[0, 2] ({name} >= 0)", signals={name: 1})


@pytest.mark.parametrize("name", ["task", "safety", "const", "region", "let", "norm", "s", "deg", "Fx", "inx"])
def test_other_words_are_good_signal_names(tmp_path, name):
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(_edit(POINT_MASS, signals={name: {"state": ["px"]}})))
    robot = load_robot(path)
    spec = stlctl.load_spec(f"task = G[0, 2] ({name} >= 0)", robot=robot)
    assert spec.robustness({name: [[0.5]] * 3}) == pytest.approx(0.5)


def test_a_huge_damping_warning_stays_readable(tmp_path):
    """joint_damping: 1e300 asked for `substeps: 692717494134719175989...` (a 300-digit number)."""
    from stlctl.robots.urdf_stability import damping_warnings

    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(_edit(ARM, joint_damping=1e300)))
    notes = damping_warnings(load_robot(path))
    assert len(notes) == 2
    for note in notes:
        assert "or more (over the 10000 allowed)" in note and len(note) < 500, note


@pytest.mark.parametrize("value", ["pybullet_data:/TwoJointRobot_w_fixedJoints.urdf",
                                   "pybullet_data: TwoJointRobot_w_fixedJoints.urdf",
                                   " pybullet_data:TwoJointRobot_w_fixedJoints.urdf "])
def test_urdf_prefix_with_a_slash_or_blanks(tmp_path, value):
    """`pybullet_data:/x.urdf` was the absolute path /x.urdf ("no such URDF file: /x.urdf")."""
    path = tmp_path / "robot.yaml"
    path.write_text(yaml.safe_dump(_edit(ARM, urdf=value)))
    assert load_robot(path).extra["urdf"].name == "TwoJointRobot_w_fixedJoints.urdf"


def test_urdf_in_the_home_directory(tmp_path, monkeypatch):
    """`urdf: ~/arm.urdf` was looked for as `<descriptor's folder>/~/arm.urdf`; the run's copy keeps it."""
    import pybullet_data

    from stlctl.robots.urdf_descriptor import portable_descriptor_text

    home = tmp_path / "home"
    home.mkdir()
    source = Path(pybullet_data.getDataPath()) / "TwoJointRobot_w_fixedJoints.urdf"
    (home / "arm.urdf").write_bytes(source.read_bytes())
    monkeypatch.setenv("HOME", str(home))
    (tmp_path / "d").mkdir()
    path = tmp_path / "d" / "robot.yaml"
    path.write_text(yaml.safe_dump(_edit(ARM, urdf="~/arm.urdf")))
    assert load_robot(path).extra["urdf"] == home / "arm.urdf"
    assert yaml.safe_load(portable_descriptor_text(path))["urdf"] == "~/arm.urdf"


@pytest.mark.parametrize("base, signal, expected", [
    (ARM, {"map": "link_position", "link": "link_2", "ofset": [0, 0, 1]},
     "signals.p.ofset: unknown argument for map 'link_position' (it takes: link, offset)"),
    (ARM, {"map": "link_tilt", "link": "link_2", "offset": [0, 0, 1]},
     "signals.p.offset: unknown argument for map 'link_tilt' (it takes: link, axis)"),
    (FLEET, {"map": "fleet_heading", "robot": 1, "robots": 2},
     "signals.p.robots: unknown argument for map 'fleet_heading' (it takes: robot)"),
])
def test_a_maps_unknown_argument_is_named(tmp_path, base, signal, expected):
    """It said "link_position() got an unexpected keyword argument 'ofset'" (Python's words)."""
    assert expected in _error(tmp_path, _edit(base, signals__p=signal))
