"""stlctl as a package: packaged data, the lookup order of names, ``python -m stlctl``, metadata.

The wheel itself (built, installed non-editable outside the repo, used from another directory) is
exercised by ``.ci/wheel_smoke.sh`` in CI; these are the cheap parts of the same promises.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

import pytest

from stlctl import resources
from stlctl.robots.descriptor import DescriptorError, list_descriptors, load_robot, resolve_robot_path

REPO = Path(__file__).resolve().parents[1]
POINT_MASS = (resources.PACKAGED_ROBOTS / "point_mass.yaml").read_text()


@pytest.fixture
def elsewhere(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A working directory outside the repo, with no $STLCTL_ROBOTS."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("STLCTL_ROBOTS", raising=False)
    monkeypatch.delenv("STLCTL_SPECS", raising=False)
    return tmp_path


def test_packaged_data_is_inside_the_package() -> None:
    assert resources.PACKAGED_ROBOTS.is_relative_to(REPO / "stlctl")
    names = {p.stem for p in resources.PACKAGED_ROBOTS.glob("*.yaml")}
    assert {"point_mass", "baxter", "firefighting", "unicycle"} <= names
    assert (resources.PACKAGED_SPECS / "point_mass_reach.stl").is_file()
    data = tomllib.loads((REPO / "pyproject.toml").read_text())["tool"]["setuptools"]["package-data"]["stlctl"]
    assert "resources/robots/*.yaml" in data and "resources/specs/**/*" in data


def test_packaged_robot_found_from_any_directory(elsewhere: Path) -> None:
    path = resolve_robot_path("point_mass")
    assert path == resources.PACKAGED_ROBOTS / "point_mass.yaml"
    assert resources.robot_index()["point_mass"][1] == "packaged"
    assert load_robot("point_mass").n_state == 4


def test_lookup_order_local_then_env_then_packaged(elsewhere: Path, tmp_path_factory: pytest.TempPathFactory,
                                                   monkeypatch: pytest.MonkeyPatch) -> None:
    env1, env2 = tmp_path_factory.mktemp("env1"), tmp_path_factory.mktemp("env2")
    # the same name in $STLCTL_ROBOTS shadows the packaged one; the first env dir wins over the second
    (env2 / "point_mass.yaml").write_text(POINT_MASS.replace("name: point_mass", "name: pm_env2"))
    (env1 / "point_mass.yaml").write_text(POINT_MASS.replace("name: point_mass", "name: pm_env1"))
    (env2 / "only_env2.yaml").write_text(POINT_MASS.replace("name: point_mass", "name: only_env2"))
    monkeypatch.setenv("STLCTL_ROBOTS", f"{env1}{os.pathsep}{env2}")
    assert resolve_robot_path("point_mass") == env1 / "point_mass.yaml"
    assert load_robot("only_env2").name == "only_env2"
    # ./robots beats both
    (elsewhere / "robots").mkdir()
    (elsewhere / "robots" / "point_mass.yaml").write_text(POINT_MASS.replace("name: point_mass", "name: pm_local"))
    assert load_robot("point_mass").name == "pm_local"
    index = resources.robot_index()
    assert index["point_mass"][1] == "./robots"
    assert index["only_env2"][1] == "$STLCTL_ROBOTS"
    assert index["baxter"][1] == "packaged"
    # the union, each name once
    stems = [p.stem for p in list_descriptors()]
    assert len(stems) == len(set(stems)) and {"only_env2", "baxter", "point_mass"} <= set(stems)


def test_a_path_always_works_and_unknown_names_list_what_is_known(elsewhere: Path) -> None:
    (elsewhere / "mine.yaml").write_text(POINT_MASS.replace("name: point_mass", "name: mine"))
    assert load_robot(str(elsewhere / "mine.yaml")).name == "mine"
    assert load_robot("mine.yaml").name == "mine"
    with pytest.raises(DescriptorError, match=r"unknown robot \(known: baxter, .*point_mass"):
        resolve_robot_path("no_such_robot")
    with pytest.raises(DescriptorError, match="no such file"):
        resolve_robot_path("missing.yaml")


def test_specs_by_name(elsewhere: Path) -> None:
    assert resources.find_spec("point_mass_reach") == resources.PACKAGED_SPECS / "point_mass_reach.stl"
    assert resources.find_spec("examples/temperature") == resources.PACKAGED_SPECS / "examples" / "temperature.stl"
    assert resources.find_spec("nope") is None
    assert resources.find_spec("here.stl") == Path("here.stl")  # a path is a path, existing or not


def test_python_dash_m_stlctl(elsewhere: Path) -> None:
    res = subprocess.run([sys.executable, "-m", "stlctl", "--help"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0, res.stderr
    assert "Usage" in res.stdout and "check" in res.stdout and "monitor" in res.stdout
    res = subprocess.run([sys.executable, "-m", "stlctl", "--version"], capture_output=True, text=True, timeout=60)
    assert res.returncode == 0 and res.stdout.strip().startswith("stlctl ")


def test_project_metadata() -> None:
    project = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]
    assert {"Homepage", "Documentation", "Issues", "Changelog"} <= set(project["urls"])
    classifiers = project["classifiers"]
    assert "Programming Language :: Python :: 3.11" in classifiers
    assert any(c.startswith("License :: OSI Approved") or c.startswith("Topic ::") for c in classifiers)
    assert project["scripts"]["stlctl"].startswith("stlctl.cli")


def test_written_files_respect_the_umask(tmp_path: Path) -> None:
    from stlctl.atomic import atomic_write_text

    old = os.umask(0o022)
    try:
        atomic_write_text(tmp_path / "a.json", "{}")
        os.umask(0o077)
        atomic_write_text(tmp_path / "b.json", "{}")
    finally:
        os.umask(old)
    assert (tmp_path / "a.json").stat().st_mode & 0o777 == 0o644
    assert (tmp_path / "b.json").stat().st_mode & 0o777 == 0o600


def test_shell_completion_is_on() -> None:
    from typer.testing import CliRunner

    from stlctl.cli import app

    r = CliRunner().invoke(app, ["--help"])
    assert r.exit_code == 0 and "--install-completion" in r.output and "--show-completion" in r.output


def test_metrics_lines_are_strict_json(tmp_path: Path) -> None:
    import json
    import math

    from stlctl.runs import RunDir

    run = RunDir(tmp_path)
    run.log("model", val_loss=float("nan"), best=float("inf"), ok=1.5)
    line = (tmp_path / "metrics.jsonl").read_text()
    assert "NaN" not in line and "Infinity" not in line
    rec = json.loads(line)
    assert rec["val_loss"] is None and rec["best"] is None and math.isclose(rec["ok"], 1.5)
