"""Text from the user's files is printed as it is written. The terminal output went through rich's
markup, which took anything like ``[p.x, p.y]`` or ``[v2]`` for a style tag and dropped it: a robot
named ``arm[v2]`` was listed as ``arm``, a descriptor's error ``expected [start, stop] with ...`` lost
its brackets, and the safety row ``[p.x, p.y] not in disc`` read `` not in disc``."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from stlctl.cli import app

ROBOT = {
    "name": "arm[v2]", "description": "A point mass with [bold]markup[/bold] and a tool at [x, y].",
    "system": "point_mass", "dt": 0.25, "state": ["px", "py", "vx", "vy"],
    "controls": {"ax": {"low": -1.0, "high": 1.0}, "ay": {"low": -1.0, "high": 1.0}},
    "init": {"low": [0, 0, 0, 0], "high": [1, 1, 0, 0]},
    "signals": {"p": {"state": ["px", "py"]}},
}


def _cli(*args: str) -> str:
    r = CliRunner().invoke(app, [str(a) for a in args], env={"COLUMNS": "400"})
    assert r.exit_code == 0, r.output
    return r.output


@pytest.fixture()
def robots_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "odd.yaml").write_text(yaml.safe_dump(ROBOT))
    (tmp_path / "robots" / "bad.yaml").write_text(yaml.safe_dump({**ROBOT, "signals": {"p": {"slice": [3, 1]}}}))
    monkeypatch.chdir(tmp_path)
    return tmp_path


def test_robots_lists_names_descriptions_and_errors_as_written(robots_dir):
    text = _cli("robots")
    assert "arm[v2]" in text
    assert "A point mass with [bold]markup[/bold]" in text  # the column is 48 characters wide
    assert "signals.p.slice: expected [start, stop] with 0 <= start < stop <= 4" in text


def test_check_prints_vector_terms_and_the_robot_name(robots_dir):
    spec = robots_dir / "s.stl"
    spec.write_text("region disc = ball([5.0, 5.0], 0.5)\ntask = F[0, 4] (p.x >= 0)\n"
                    "safety = G[0, 4] ([p.x, p.y] not in disc)\n")
    text = _cli("check", spec, "--robot", "robots/odd.yaml")
    assert "(robot arm[v2])" in text
    assert text.count("[p.x, p.y] not in disc") == 2  # the formula tree and the CBF row


def test_monitor_prints_trace_paths_as_written(tmp_path):
    spec = tmp_path / "s.stl"
    spec.write_text("task = G[0, 2] (x >= 0)\n")
    trace = tmp_path / "run[a].csv"
    trace.write_text("x\n1\n2\n3\n")
    assert "run[a].csv" in _cli("monitor", spec, trace)


def test_presets_print_descriptions_as_written(tmp_path, monkeypatch):
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "quick.yaml").write_text(yaml.safe_dump(
        {"description": "fewer runs [cheap]", "settings": {"n_init_runs": 10}}))
    monkeypatch.chdir(tmp_path)
    assert "fewer runs [cheap]" in _cli("presets")
