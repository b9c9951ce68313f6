"""``--preset``: named bundles of settings, their lookup, precedence and errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.loop.config import TrainConfig, resolve
from stlctl.presets import PACKAGED_PRESETS, load_preset, preset_index

ROOT = Path(__file__).resolve().parents[1]
runner = CliRunner()


def changed(*args: str) -> dict[str, object]:
    r = runner.invoke(app, ["settings", "--changed", "--json", *args])
    assert r.exit_code == 0, r.output
    return {row["key"]: row["value"] for row in json.loads(r.stdout)}


def flat(d: dict, prefix: str = "") -> dict[str, object]:
    out: dict[str, object] = {}
    for k, v in d.items():
        out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {prefix + k: v})
    return out


@pytest.mark.parametrize("name", sorted(p.stem for p in PACKAGED_PRESETS.glob("*.yaml")))
def test_every_packaged_preset_loads_and_changes_exactly_its_settings(name: str) -> None:
    p = load_preset(name)
    assert p.description, f"{p.path}: a preset needs a one-line description"
    resolve(p.settings)  # every key and value is a valid setting
    assert changed("--preset", name) == flat(p.settings)


def test_lean_preset_spends_fewer_system_runs_than_the_default() -> None:
    assert "lean" in preset_index()
    lean = resolve(load_preset("lean").settings)
    default = TrainConfig()
    assert lean.n_init_runs < default.n_init_runs
    assert lean.cycles == default.cycles and lean.runs_per_cycle == default.runs_per_cycle


def test_precedence_defaults_robot_preset_then_set(tmp_path: Path) -> None:
    # point_mass.yaml's train: section sets run_steps: 20; a preset beats it, --set beats the preset
    f = tmp_path / "mine.yaml"
    f.write_text("description: shorter runs\nsettings:\n  run_steps: 10\n  model: {max_epochs: 7}\n")
    assert changed("--robot", "point_mass")["run_steps"] == 20
    got = changed("--robot", "point_mass", "--preset", str(f))
    assert got["run_steps"] == 10 and got["model.max_epochs"] == 7
    got = changed("--robot", "point_mass", "--preset", str(f), "--set", "run_steps=12")
    assert got["run_steps"] == 12 and got["model.max_epochs"] == 7


def test_a_new_run_records_the_resolved_values_and_resumes_without_the_preset(tmp_path: Path) -> None:
    f = tmp_path / "mine.yaml"
    f.write_text("description: tiny\nsettings:\n  n_init_runs: 5\n  runs_per_cycle: 6\n")
    run = tmp_path / "run"
    r = runner.invoke(app, ["collect", str(ROOT / "specs" / "point_mass_reach.stl"), "--robot", "point_mass",
                            "--run", str(run), "--preset", str(f), "--set", "n_init_runs=3"])
    assert r.exit_code == 0, r.output
    cfg = yaml.safe_load((run / "config.yaml").read_text())["train"]
    assert cfg["n_init_runs"] == 3 and cfg["runs_per_cycle"] == 6
    assert len(list((run / "data").glob("run-*.npz"))) == 3
    f.unlink()  # the run no longer needs the preset file
    r = runner.invoke(app, ["train", "--resume", str(run), "--preset", "lean"])
    assert r.exit_code == 1 and "--preset" in r.output and "Traceback" not in r.output


def test_a_presets_folder_in_the_working_directory_is_found_first(tmp_path: Path,
                                                                  monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "lean.yaml").write_text("description: my own lean\nsettings:\n  cycles: 2\n")
    monkeypatch.chdir(tmp_path)
    assert changed("--preset", "lean") == {"cycles": 2}


@pytest.mark.parametrize("text, message", [
    ("description: x\nsettings:\n  n_init_runz: 5\n", "unknown setting 'n_init_runz'"),
    ("description: x\nsettings:\n  n_init_runs: -5\n", "n_init_runs"),
    ("description: x\nsettings:\n  model: {lr: fast}\n", "model.lr"),
    ("description: x\nsettings: [1, 2]\n", "settings: expected a non-empty mapping"),
    ("description: x\nsettings: {}\n", "settings: expected a non-empty mapping"),
    ("descripton: x\nsettings: {cycles: 2}\n", "unknown key 'descripton'"),
    ("description: x\nsettings:\n\tcycles: 2\n", ":3:"),
    ("- just a list\n", "expected a mapping"),
])
def test_bad_preset_files_are_named_with_what_is_wrong(tmp_path: Path, text: str, message: str) -> None:
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    r = runner.invoke(app, ["settings", "--preset", str(f)])
    assert r.exit_code == 1, r.output
    assert str(f) in r.output.replace("\n", "") and message in r.output.replace("\n", ""), r.output
    assert "Traceback" not in r.output


def test_unknown_preset_name_lists_the_known_ones() -> None:
    r = runner.invoke(app, ["settings", "--preset", "leen"])
    assert r.exit_code == 1 and "unknown preset" in r.output and "lean" in r.output, r.output
    r = runner.invoke(app, ["settings", "--preset", "missing.yaml"])
    assert r.exit_code == 1 and "no such file" in r.output, r.output


def test_presets_lists_packaged_and_local_ones_and_survives_a_broken_file(tmp_path: Path,
                                                                        monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "presets").mkdir()
    (tmp_path / "presets" / "quick.yaml").write_text("description: two cycles\nsettings: {cycles: 2}\n")
    (tmp_path / "presets" / "broken.yaml").write_text("settings: [\n")
    monkeypatch.chdir(tmp_path)
    r = runner.invoke(app, ["presets", "--json"])
    assert r.exit_code == 0, r.output
    doc = {d["name"]: d for d in json.loads(r.stdout)}
    assert doc["lean"]["from"] == "packaged" and doc["quick"]["from"] == "./presets"
    assert doc["quick"]["settings"] == {"cycles": 2} and doc["broken"]["description"].startswith("INVALID")
