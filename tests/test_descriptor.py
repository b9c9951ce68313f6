"""Robot descriptor errors name the file, the key and what is wrong."""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from stlctl.robots.descriptor import DescriptorError, load_robot

GOOD: dict[str, Any] = {
    "name": "pm",
    "system": "point_mass",
    "dt": 0.25,
    "state": ["px", "py", "vx", "vy"],
    "controls": {"ax": {"low": -1.0, "high": 1.0}, "ay": {"low": -1.0, "high": 1.0}},
    "init": {"low": [0, 0, 0, 0], "high": [1, 1, 0, 0]},
    "signals": {"p": {"state": ["px", "py"]}},
}

FLEET: dict[str, Any] = {
    "name": "one",
    "system": "fleet",
    "dt": "1/3",
    "substeps": 40,
    "state": ["px", "py", "s", "c"],
    "controls": {"v": {"low": 0.0, "high": 0.75}, "omega": {"low": -1.5, "high": 1.5}},
    "init": {"robots": [{"region": "start", "heading_deg": [-30, 30]}]},
    "signals": {"p": {"state": ["px", "py"]}},
    "scene": {"arena": {"lo": [0, 0], "hi": [4, 3]}, "regions": {"start": {"lo": [0.5, 0.5], "hi": [1, 1]}}},
}


def _write(tmp_path: Path, data: dict[str, Any], name: str = "bad.yaml") -> Path:
    path = tmp_path / name
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


def _error(tmp_path: Path, data: dict[str, Any], make_system: bool = False) -> str:
    path = _write(tmp_path, data)
    with pytest.raises(DescriptorError) as info:
        robot = load_robot(path)
        if make_system:
            robot.make_system().close()
    message = str(info.value)
    assert message.startswith(f"{path}: "), message  # the file comes first
    return message


def _edit(base: dict[str, Any], path: str, value: Any) -> dict[str, Any]:
    """A deep copy of ``base`` with ``a.b.c`` set (or deleted when ``value`` is ...)."""
    data = copy.deepcopy(base)
    *parents, last = path.split(".")
    node = data
    for key in parents:
        node = node[key]
    if value is ...:
        del node[last]
    else:
        node[last] = value
    return data


def test_good_descriptors_load(tmp_path):
    assert load_robot(_write(tmp_path, GOOD, "pm.yaml")).n_state == 4
    robot = load_robot(_write(tmp_path, FLEET, "one.yaml"))
    system = robot.make_system()
    try:
        assert system.n == 1
    finally:
        system.close()


def test_empty_optional_sections_are_absent(tmp_path):
    """`scene:` or `params:` with nothing under it (YAML null) was "expected a mapping", and a null
    description became the text "None"."""
    data = {**GOOD, "description": None, "scene": None, "params": None, "train": None, "structure": None}
    robot = load_robot(_write(tmp_path, data, "pm.yaml"))
    assert (robot.description, robot.scene, robot.params, robot.train) == ("", {}, {}, {})


def test_unknown_system(tmp_path):
    msg = _error(tmp_path, _edit(GOOD, "system", "hovercraft"))
    assert "system: unknown system 'hovercraft'" in msg
    assert "point_mass" in msg and "fleet" in msg  # lists what is registered


def test_wrong_vector_length(tmp_path):
    msg = _error(tmp_path, _edit(GOOD, "init.low", [0, 0, 0]))
    assert "init.low: expected a list of 4 numbers (one per state), got 3" in msg


def test_low_greater_than_high(tmp_path):
    msg = _error(tmp_path, _edit(GOOD, "controls.ay", {"low": 2.0, "high": -1.0}))
    assert "controls.ay: low > high (2.0 > -1.0)" in msg
    msg = _error(tmp_path, _edit(GOOD, "init.high", [1, -1, 0, 0]))
    assert "init.low[1]: low > high" in msg


@pytest.mark.parametrize("key", ["system", "dt", "state", "controls", "init", "signals"])
def test_missing_key(tmp_path, key):
    msg = _error(tmp_path, _edit(GOOD, key, ...))
    assert f"{key}: missing required key" in msg


def test_unknown_signal_map(tmp_path):
    msg = _error(tmp_path, _edit(GOOD, "signals.p", {"map": "teleport"}))
    assert "signals.p.map: unknown signal map 'teleport'" in msg
    assert "fleet_heading" in msg  # lists the known maps


def test_bad_signal_map_arguments(tmp_path):
    msg = _error(tmp_path, _edit(FLEET, "signals.h", {"map": "fleet_heading", "robot": 0}))
    assert "signals.h: bad arguments for map 'fleet_heading'" in msg and "robot" in msg


# ---------------------------------------------------------------- checks made by the fleet system


def test_fleet_state_size_must_match_robots(tmp_path):
    data = _edit(FLEET, "params", {"n_robots": 2})
    msg = _error(tmp_path, data, make_system=True)
    assert "state: a fleet of 2 needs 8 states" in msg


def test_fleet_start_entries(tmp_path):
    msg = _error(tmp_path, _edit(FLEET, "init.robots", []), make_system=True)
    assert "init.robots: expected a list of 1 start entries, got 0" in msg
    msg = _error(tmp_path, _edit(FLEET, "init.robots", [{"region": "garage"}]), make_system=True)
    assert "init.robots[0].region: unknown scene region 'garage'" in msg and "start" in msg
    bad_heading = [{"region": "start", "heading_deg": [30, -30]}]
    msg = _error(tmp_path, _edit(FLEET, "init.robots", bad_heading), make_system=True)
    assert "init.robots[0].heading_deg: expected [low, high] degrees" in msg


def test_fleet_scene_regions(tmp_path):
    msg = _error(tmp_path, _edit(FLEET, "scene.regions.start", {"lo": [1, 1], "hi": [0.5, 2]}),
                 make_system=True)
    assert "scene.regions.start.lo[0]: lo must be < hi" in msg
    msg = _error(tmp_path, _edit(FLEET, "scene.regions.start", {"center": [1, 1, 0], "radius": 1}),
                 make_system=True)
    assert "scene.regions.start.center: expected [x, y] (2 numbers)" in msg
    msg = _error(tmp_path, _edit(FLEET, "params", {"wheel_torgue": 0.3}), make_system=True)
    assert "params.wheel_torgue: unknown fleet parameter" in msg
    msg = _error(tmp_path, _edit(FLEET, "init.min_separation", 0.2), make_system=True)
    assert "init.min_separation: expected a number >= 0.3485" in msg


def test_system_checks_run_at_load_without_starting_the_simulation(tmp_path):
    # load_robot runs the system's own check_descriptor, so system-specific keys fail at load
    with pytest.raises(DescriptorError, match=r"init\.robots\[0\]\.box\.lo\[0\]: lo must be < hi"):
        load_robot(_write(tmp_path, _edit(FLEET, "init.robots", [{"box": {"lo": [0, 0], "hi": [0, 1]}}])))
    with pytest.raises(DescriptorError, match=r"params\.damping: expected a number >= 0"):
        load_robot(_write(tmp_path, _edit(GOOD, "params", {"damping": -1})))


def test_system_hooks_add_keys_and_maps(tmp_path):
    """A system's own top-level keys (``descriptor_keys``), checked by ``validate_extra`` before the
    signals, and its own maps (``descriptor_signal_maps``), which see the validated keys."""
    import torch

    from stlctl.robots.point_mass import PointMass
    from stlctl.robots.system import SignalMap, register_system

    def scaled(ctx, index=0):  # noqa: ANN001, ANN202 - a map made from the descriptor's own key
        k = ctx.extra["gain"]
        return 1, lambda x: k * x[..., index:index + 1]

    @register_system("hooked_point_mass")
    class Hooked(PointMass):
        descriptor_keys = ("gain",)

        @classmethod
        def validate_extra(cls, ctx):  # noqa: ANN001, ANN206
            if not isinstance(ctx.extra.get("gain"), (int, float)):
                raise DescriptorError(ctx.path, "gain", "expected a number")
            return {"gain": 2.0 * ctx.extra["gain"]}

        @classmethod
        def descriptor_signal_maps(cls, ctx):  # noqa: ANN001, ANN206
            return {"scaled": SignalMap("scaled", scaled, "gain * state[index]")}

    data = {**GOOD, "system": "hooked_point_mass", "gain": 1.5, "signals": {"s": {"map": "scaled", "index": 1}}}
    robot = load_robot(_write(tmp_path, data))
    assert robot.extra == {"gain": 3.0}
    assert torch.equal(robot.signals["s"].fn(torch.tensor([[0.0, 2.0, 0.0, 0.0]])), torch.tensor([[6.0]]))
    assert "gain: expected a number" in _error(tmp_path, {**data, "gain": "big"})
    assert "gain: unknown key" in _error(tmp_path, {**GOOD, "gain": 1.5})  # not a key of point_mass
    msg = _error(tmp_path, {**data, "signals": {"s": {"map": "scaled", "axis": 1}}})
    assert "signals.s.axis: unknown argument for map 'scaled' (it takes: index)" in msg


@pytest.mark.parametrize("pairs", [[[0, 0]], [[0, 1], [1, 2]], [[0, 1], [2, 0]], [[True, False]]])
def test_sincos_pairs_of_two_different_states_each_once(tmp_path, pairs):
    """A pair [i, i] or a state in two pairs was accepted, and the model's projection onto the unit
    circle then overwrote one with the other (qa_robots); booleans are not state indices."""
    msg = _error(tmp_path, _edit(GOOD, "structure", {"sincos": pairs}))
    assert "structure.sincos[" in msg


def test_disjoint_sincos_pairs_load(tmp_path):
    robot = load_robot(_write(tmp_path, _edit(GOOD, "structure", {"sincos": [[0, 1], [3, 2]]}), "pm.yaml"))
    assert robot.sincos_pairs == ((0, 1), (3, 2))


@pytest.mark.parametrize("damping", [1e-300, 1e-12, 1e-9, 1e-6, 1e-4, 1e-3, 0.5, 4.0, 1e3, 1e300])
def test_point_mass_with_any_damping_integrates_exactly(tmp_path, damping):
    """A small ``params.damping`` lost the position's response to cancellation: 1e-9 moved the mass
    -20.7 m in 0.25 s from rest under a = 1 (qa_robots). Against the closed form, in high precision."""
    from decimal import Decimal, getcontext

    robot = load_robot(_write(tmp_path, _edit(GOOD, "params", {"damping": damping}), "pm.yaml"))
    system = robot.make_system()
    system.reset(np.array([0.0, 0.0, 1.0, 0.0]))
    x = system.step(np.array([1.0, 0.0]))
    getcontext().prec = 700  # the closed form cancels as badly as the old code: enough digits for c = 1e-300
    c, t = Decimal(damping), Decimal("0.25")
    e = (-c * t).exp()
    v = e + (1 - e) / c                               # from v0 = 1 under a = 1
    p = (1 - e) / c + (t - (1 - e) / c) / c           # the same, integrated
    assert x[2] == pytest.approx(float(v), rel=1e-12, abs=1e-300)
    assert x[0] == pytest.approx(float(p), rel=1e-12, abs=1e-300)
