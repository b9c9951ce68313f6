"""The command line, through typer's CliRunner: output, exit codes, and clean errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlctl.cli import app

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "specs" / "examples"
runner = CliRunner()


def run(*args: str):  # noqa: ANN201
    return runner.invoke(app, [str(a) for a in args])


def write(tmp_path: Path, text: str, name: str = "s.stl") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def test_version_and_help() -> None:
    r = run("--version")
    assert r.exit_code == 0 and "stlctl 0." in r.output
    r = run("check", "--help")
    assert r.exit_code == 0 and "--robot" in r.output and "horizon" in r.output


def test_help_shows_no_rest_markup() -> None:
    """Every command's help is its docstring, written in reST for the API docs: ``x`` showed its double
    backticks on the terminal (qa). It reads as 'x' now; the docstrings keep their markup."""
    from stlctl.cli import export_cmd

    commands = [[], ["robots"], ["robots", "show"]] + [[c.name or c.callback.__name__.replace("_", "-")]
                                                       for c in app.registered_commands]
    for cmd in commands:
        r = run(*cmd, "--help")
        assert r.exit_code == 0 and "``" not in r.output, (cmd, r.output)
    assert "'sys.path.insert(0, DIR); from stlctl_controller import Controller;" in " ".join(
        run("export", "--help").output.replace("│", " ").split())
    assert "``sys.path.insert" in export_cmd.export_cmd.__doc__


def test_help_paragraphs_are_not_cut_mid_sentence() -> None:
    """The command list of 'stlctl --help' kept the docstrings' 100-column line breaks: at any width
    'check' read 'and each safety' / 'conjunct with its CBF class' on two lines (qa). Each paragraph
    is one reflowed line now; a blank line in a docstring still starts a new paragraph."""
    r = CliRunner().invoke(app, ["--help"], env={"COLUMNS": "250"})
    assert r.exit_code == 0
    assert any("and each safety conjunct with its CBF class" in line for line in r.output.splitlines()), r.output
    monitor = CliRunner().invoke(app, ["monitor", "--help"], env={"COLUMNS": "250"}).output
    assert any(line.strip().startswith("Exit status: 0 ok") for line in monitor.splitlines()), monitor


def test_an_interrupt_says_how_to_continue(capsys: pytest.CaptureFixture[str]) -> None:
    """Ctrl-C in a command without a run to resume (a sweep, eval) ended mid-sentence:
    'interrupted; finished steps are saved, continue' (qa)."""
    import importlib

    import typer

    app_module = importlib.import_module("stlctl.cli.app")  # the module, not the Typer it exports

    for resume, ending in ((None, "continue by running the same command again"),
                           (Path("runs/r"), "continue with: stlctl train --resume runs/r")):
        with pytest.raises(typer.Exit) as exit_info, app_module.boundary(resume):
            raise KeyboardInterrupt
        assert exit_info.value.exit_code == 130
        assert capsys.readouterr().err.strip().endswith(ending)


def test_check_prints_tree_horizon_signals_and_safety_classes() -> None:
    r = run("check", EXAMPLES / "planar_reach.stl", "--robot", "point_mass")
    assert r.exit_code == 0, r.output
    assert "horizon: 16 steps = 4 s" in r.output
    assert "U[0, 4]" in r.output and "F[0, 12]" in r.output
    assert "convex quadratic" in r.output and "affine" in r.output
    assert "signals: p (2)" in r.output


def test_check_without_dt_on_seconds_is_a_clean_error(tmp_path: Path) -> None:
    r = run("check", write(tmp_path, "# seconds need a dt\ntask = F[0, 2s] (x >= 1)"))
    assert r.exit_code == 1
    assert "s.stl:2:13" in r.output and "needs the control period" in r.output
    assert "--robot" in r.output and "Traceback" not in r.output


@pytest.mark.parametrize("text,needle,loc", [
    ("task = F[0, 2] (x > 1", "ends in the middle", "s.stl:1:"),
    ("task = F[2, 1] (x > 1)", "lower bound exceeds", "s.stl:1:9"),
    ("task = F[0, 0.3s] (x > 1)", "not a whole number", "s.stl:1:13"),
    ("const a = 1\nconst a = 2\ntask = F[0,1] x > a", "already defined", "s.stl:2:7"),
    ("task = F[0, 2] ([x, y] > 1)", "2-vector where a scalar", "s.stl:1:17"),
])
def test_check_errors_are_one_screen(tmp_path: Path, text: str, needle: str, loc: str) -> None:
    r = run("check", write(tmp_path, text), "--dt", "0.25")
    assert r.exit_code == 1
    assert needle in r.output and loc in r.output
    assert "^" in r.output and "Traceback" not in r.output
    assert len(r.output.splitlines()) <= 12


def test_check_missing_file_and_horizon_too_long(tmp_path: Path) -> None:
    r = run("check", tmp_path / "nope.stl")
    assert r.exit_code == 1 and "no such spec file" in r.output
    r = run("check", write(tmp_path, "task = F[0, 40] (x > 1)"), "--steps", "30")
    assert r.exit_code == 1 and "needs 40 steps" in r.output


def test_check_unknown_robot(tmp_path: Path) -> None:
    r = run("check", write(tmp_path, "task = F[0, 4] (x > 1)"), "--robot", "no_such_robot")
    assert r.exit_code == 1 and "unknown robot" in r.output and "Traceback" not in r.output


def test_monitor_table_and_json() -> None:
    traces = [EXAMPLES / "heater_ok.csv", EXAMPLES / "heater_overshoot.csv"]
    r = run("monitor", EXAMPLES / "temperature.stl", *traces)
    assert r.exit_code == 0, r.output
    assert "1 of 2 traces satisfy" in r.output
    r = run("monitor", EXAMPLES / "temperature.stl", *traces, "--json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.output)
    assert [Path(x["trace"]).name for x in rows] == ["heater_ok.csv", "heater_overshoot.csv"]
    assert rows[0]["satisfied"] is True and rows[0]["robustness"] > 0
    assert rows[1]["satisfied"] is False and rows[1]["robustness"] < 0


def test_monitor_vector_columns_and_time_column_dt() -> None:
    traces = [EXAMPLES / "planar_arc.csv", EXAMPLES / "planar_straight.csv"]
    r = run("monitor", EXAMPLES / "planar_reach.stl", *traces, "--json")
    assert r.exit_code == 0, r.output
    arc, straight = json.loads(r.output)
    assert arc["satisfied"] and not straight["satisfied"]  # the straight line crosses the rock
    for sem in ("sound", "lse"):
        r = run("monitor", EXAMPLES / "planar_reach.stl", *traces, "--json", "--semantics", sem)
        assert r.exit_code == 0, r.output
        assert [x["satisfied"] for x in json.loads(r.output)] == [True, False]


def test_monitor_hand_checked_value(tmp_path: Path) -> None:
    spec = write(tmp_path, "task = F[1, 3] (x >= 2)")
    csv = write(tmp_path, "x\n0\n1\n3\n0\n1\n0\n", "f1.csv")  # stl-semantics.md case F1
    r = run("monitor", spec, csv, "--json")
    assert json.loads(r.output)[0]["robustness"] == pytest.approx(1.0)
    spec = write(tmp_path, "task = (x >= 0) U[0, 2] (y >= 1)", "u.stl")
    csv = write(tmp_path, "x,y\n2,0\n1,0\n-1,3\n3,0\n", "u1.csv")  # case U1: NS -1, strict +1
    assert json.loads(run("monitor", spec, csv, "--json").output)[0]["robustness"] == pytest.approx(-1.0)
    r = run("monitor", spec, csv, "--json", "--strict-until")
    assert json.loads(r.output)[0]["robustness"] == pytest.approx(1.0)


@pytest.mark.parametrize("csv,needle", [
    ("x\n1\n2\n", "2 samples, but the formula needs 4"),  # too short: hrz 3
    ("x\n1\nabc\n0\n0\n", "'abc' is not a number"),
    ("y\n1\n2\n3\n4\n", "unknown name 'x'"),
    ("x,y\n1\n", "1 values but the header has 2"),
    ("", "empty file"),
])
def test_monitor_bad_traces(tmp_path: Path, csv: str, needle: str) -> None:
    spec = write(tmp_path, "task = F[1, 3] (x >= 2)")
    r = run("monitor", spec, write(tmp_path, csv, "bad.csv"))
    assert r.exit_code == 1, r.output
    assert "Traceback" not in r.output
    assert needle in r.output


def test_a_bug_prints_its_traceback_and_says_it_is_a_bug(monkeypatch: pytest.MonkeyPatch) -> None:
    import stlctl.api.specs

    def broken(*args: object, **kwargs: object) -> None:
        raise RuntimeError("kaboom inside stlctl")

    monkeypatch.setattr(stlctl.api.specs, "check_spec", broken)
    r = run("check", EXAMPLES / "planar_reach.stl")
    assert r.exit_code == 70, r.output
    assert "Traceback" in r.output and "kaboom inside stlctl" in r.output
    assert "bug in stlctl" in r.output and "/issues" in r.output


@pytest.mark.parametrize("setting,needle", [
    ("model.n_samples=10", "model.n_samples: this setting was removed"),
    ("improve.seed=3", "improve.seed: this setting was removed"),
    ("explore.distribution=cauchy", "explore.distribution: expected one of uniform, gaussian"),
    ("explore.correlation=1.5", "explore.correlation: must be in [0, 1)"),
    ("cbf.weights=[1, 2, 3]", "cbf.weights: expected 2 values"),
    ("nonsense", "expected KEY=VALUE"),
])
def test_bad_settings_are_refused_before_any_work(tmp_path: Path, setting: str, needle: str) -> None:
    run_dir = tmp_path / "run"
    r = run("train", ROOT / "specs" / "point_mass_reach.stl", "--robot", "point_mass", "--run", run_dir,
            "--set", setting)
    assert r.exit_code == 1 and needle in r.output and "Traceback" not in r.output, r.output
    assert not run_dir.exists()  # nothing was created, let alone trained


def test_settings_lists_every_key_with_the_robots_values() -> None:
    r = run("settings", "--robot", "firefighting", "--changed", "--json")
    assert r.exit_code == 0, r.output
    rows = {d["key"]: d for d in json.loads(r.output)}
    assert rows["cycles"]["value"] == 4 and rows["cycles"]["default"] == 5
    assert rows["cbf.weights"]["value"] == [1.0, 0.03, 1.0, 0.03, 1.0, 0.03] and rows["run_steps"]["value"] == 45
    assert "model.lr" not in rows  # --changed: only what differs from the defaults
    r = run("settings", "--json", "--set", "model.lr=0.01")
    every = {d["key"]: d for d in json.loads(r.output)}
    assert every["model.lr"]["value"] == 0.01 and every["model.lr"]["help"].startswith("Adam learning rate")
    assert {"explore.amplitude", "cbf.n_z", "improve.n_rollouts", "eval_workers"} <= set(every)
    assert not {"model.seed", "model.n_samples", "improve.seed"} & set(every)


def test_running_out_of_memory_is_reported_as_input_not_as_a_bug(monkeypatch) -> None:
    # what torch's CPU allocator raises when a setting (here a policy 1e9 wide) asks for 64 GB
    import stlctl.api.training as training

    def fail(*args, **kwargs):
        raise RuntimeError("[enforce fail at alloc_cpu.cpp:127] err == 0. DefaultCPUAllocator: can't allocate "
                           "memory: you tried to allocate 64000000000 bytes. Error code 12")

    monkeypatch.setattr(training, "settings_rows", fail)
    r = runner.invoke(app, ["settings"])
    assert r.exit_code == 1, r.output
    assert "out of memory" in r.output and "policy.width" in r.output and "Traceback" not in r.output
    monkeypatch.setattr(training, "settings_rows", lambda *a, **k: (_ for _ in ()).throw(RuntimeError("other")))
    r = runner.invoke(app, ["settings"])
    assert r.exit_code == 70 and "This is a bug" in r.output   # any other RuntimeError is still a bug
