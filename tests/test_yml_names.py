"""Descriptors and presets saved as `.yml` are found by name like `.yaml` ones: `robots/arm.yml` was
taken as a path when given as one, but `stlctl robots` did not list it and `--robot arm` said
"unknown robot"."""

from __future__ import annotations

import yaml
from typer.testing import CliRunner

import stlctl
from stlctl.cli import app
from stlctl.resources import find_robot

ROBOT = {
    "system": "point_mass", "dt": 0.25, "state": ["px", "py", "vx", "vy"],
    "controls": {"ax": {"low": -1.0, "high": 1.0}, "ay": {"low": -1.0, "high": 1.0}},
    "init": {"low": [0, 0, 0, 0], "high": [1, 1, 0, 0]}, "signals": {"p": {"state": ["px", "py"]}},
}


def test_yml_descriptors_and_presets_are_found_by_name(tmp_path, monkeypatch):
    for folder, name, data in (("robots", "arm.yml", ROBOT), ("robots", "both.yml", {**ROBOT, "dt": 0.5}),
                               ("robots", "both.yaml", ROBOT),
                               ("presets", "quick.yml", {"description": "few runs", "settings": {"n_init_runs": 7}})):
        (tmp_path / folder).mkdir(exist_ok=True)
        (tmp_path / folder / name).write_text(yaml.safe_dump(data))
    monkeypatch.chdir(tmp_path)
    assert find_robot("arm") is not None and find_robot("arm").name == "arm.yml"
    assert stlctl.load_robot("arm").name == "arm"
    assert stlctl.load_robot("both").dt == 0.25  # in one folder, x.yaml wins over x.yml
    r = CliRunner().invoke(app, ["robots"], env={"COLUMNS": "300"})
    assert r.exit_code == 0 and "│ arm " in r.output, r.output
    r = CliRunner().invoke(app, ["settings", "--preset", "quick", "--changed"], env={"COLUMNS": "300"})
    assert r.exit_code == 0 and "n_init_runs" in r.output and "7" in r.output, r.output


def test_a_folder_given_to_load_robot_finds_yml_too(tmp_path):
    from stlctl.robots.descriptor import list_descriptors, load_robot

    (tmp_path / "arm.yml").write_text(yaml.safe_dump(ROBOT))
    assert [p.name for p in list_descriptors(tmp_path)] == ["arm.yml"]
    assert load_robot("arm", tmp_path).name == "arm"
