"""The command line for scripts: --json (strict), exit codes, packaged names, fast start, check's aids."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.resources import PACKAGED_SPECS

EX = PACKAGED_SPECS / "examples"


def run(*args: object) -> object:
    return CliRunner().invoke(app, [str(a) for a in args])


def test_check_json_by_packaged_name() -> None:
    r = run("check", "point_mass_reach", "--robot", "point_mass", "--json")
    assert r.exit_code == 0, r.output
    doc = json.loads(r.stdout)
    assert doc["robot"] == "point_mass" and doc["horizon"] == 20 and doc["samples_needed"] == 21
    assert doc["signals"] == {"p": 2} and doc["dt"] == 0.25
    assert [b["class"] for b in doc["barriers"]] == ["convex quadratic"] + ["affine"] * 4
    assert doc["start_violations"] == []          # the packaged spec fits the robot's starts


def test_check_warns_about_conjuncts_false_at_the_start(tmp_path: Path) -> None:
    spec = tmp_path / "low.stl"
    spec.write_text("region goal = ball([1.2, 0.0], 0.3)\ntask = F[0, 4s] (p in goal)\n"
                    "safety = G[0, 5s] (p.x >= -1.5)\n")
    r = run("check", spec, "--robot", "point_mass")
    assert r.exit_code == 0, r.output
    line = [ln for ln in r.output.splitlines() if ln.startswith("warning:")]
    assert len(line) == 1 and "G[0, 5s] (p.x >= -1.5) is violated at t = 0 from" in line[0]
    pct = float(line[0].split(" from ")[1].split("%")[0])
    assert 15 < pct < 35                           # px ~ U[-1.6, -1.2]: a quarter below -1.5
    doc = json.loads(run("check", spec, "--robot", "point_mass", "--json").stdout)
    assert doc["start_violations"][0]["fraction"] == pytest.approx(pct / 100, abs=0.006)


def test_filter_restriction_only_with_a_robot(tmp_path: Path) -> None:
    spec = tmp_path / "s.stl"
    spec.write_text("task = G[0, 2] (x > 1)\nsafety = G[0,2] (abs(x) >= 1)")
    r = run("check", spec)
    assert r.exit_code == 0, r.output
    assert "cannot give safety-filter rows" in r.output and "not affine or quadratic" in r.output
    box = tmp_path / "box.stl"
    box.write_text("region obs = box([0, 0], [1, 1])\ntask = F[0, 5] (p.x >= 1.5)\nsafety = G[0, 5] (p not in obs)")
    r = run("check", box, "--robot", "point_mass")
    assert r.exit_code == 1 and "box.stl:3:19" in r.output and "stlctl monitor` takes any formula" in r.output
    csv = tmp_path / "t.csv"
    csv.write_text("p.x,p.y\n" + "".join(f"{0.5 * k},-1\n" for k in range(7)))
    r = run("monitor", box, csv, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)[0]["satisfied"] is True


def test_monitor_exit_codes_and_strict_json(tmp_path: Path) -> None:
    traces = [EX / "heater_ok.csv", EX / "heater_overshoot.csv"]
    r = run("monitor", EX / "temperature.stl", *traces, "--fail-on-violation")
    assert r.exit_code == 3 and "1 of 2 traces satisfy" in r.output
    r = run("monitor", EX / "temperature.stl", traces[0], "--fail-on-violation")
    assert r.exit_code == 0
    r = run("monitor", EX / "temperature.stl", *traces)
    assert r.exit_code == 0                        # without the flag a violation is not an error
    r = run("monitor", tmp_path / "none.stl", traces[0])
    assert r.exit_code == 1
    r = run("monitor", EX / "temperature.stl", traces[0], "--no-such-option")
    assert r.exit_code == 2
    # a robustness that overflows to inf is null in the JSON, never Infinity
    spec, csv = tmp_path / "big.stl", tmp_path / "big.csv"
    spec.write_text("task = G[0, 1] (x * x >= 1)")
    csv.write_text("x\n1e200\n1e200\n")
    r = run("monitor", spec, csv, "--json")
    assert r.exit_code == 0, r.output
    assert "Infinity" not in r.stdout and "NaN" not in r.stdout
    doc = json.loads(r.stdout)
    assert doc[0]["robustness"] is None and doc[0]["satisfied"] is True
    r = run("monitor", spec, csv, "--json", "--semantics", "sound")   # inf - inf: refused, not printed
    assert r.exit_code == 1 and "undefined (NaN)" in r.output


def test_the_numpy_monitor_gives_the_engines_results(tmp_path: Path) -> None:
    from stlctl.api.scripting import fast_monitor
    from stlctl.monitor import monitor_traces

    cases = [(EX / "temperature.stl", sorted(EX.glob("heater_*.csv"))),
             (EX / "planar_reach.stl", sorted(EX.glob("planar_*.csv")))]
    touch = tmp_path / "touch.csv"                    # robustness exactly 0: the verdict decides
    touch.write_text("x\n1\n1\n")
    spec = tmp_path / "ge.stl"
    spec.write_text("task = G[0, 1] (x >= 1)")
    cases.append((spec, [touch]))
    for spec_path, traces in cases:
        fast, ref = fast_monitor(spec_path, traces), monitor_traces(spec_path, traces)
        assert [(r.path, r.samples, r.satisfied, r.boundary) for r in fast] == \
               [(r.path, r.samples, r.satisfied, r.boundary) for r in ref]
        for a, b in zip(fast, ref, strict=True):
            assert a.robustness == pytest.approx(b.robustness, abs=1e-12)
    assert fast[0].boundary and fast[0].satisfied
    short = tmp_path / "short.csv"
    short.write_text("temp,power\n20,0\n")
    with pytest.raises(Exception, match="1 samples, but the formula needs 21") as e1:
        fast_monitor(EX / "temperature.stl", [short])
    with pytest.raises(Exception, match="1 samples, but the formula needs 21") as e2:
        monitor_traces(EX / "temperature.stl", [short])
    assert str(e1.value) == str(e2.value)


def test_robots_json_says_where_each_comes_from(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    mine = tmp_path / "mine"
    mine.mkdir()
    src = (PACKAGED_SPECS.parent / "robots" / "point_mass.yaml").read_text()
    (mine / "pm2.yaml").write_text(src.replace("name: point_mass", "name: pm2"))
    monkeypatch.setenv("STLCTL_ROBOTS", str(mine))
    monkeypatch.chdir(tmp_path)
    r = run("robots", "--json")
    assert r.exit_code == 0, r.output
    doc = {d["name"]: d for d in json.loads(r.stdout)}
    assert doc["pm2"]["from"] == "$STLCTL_ROBOTS" and doc["baxter"]["from"] == "packaged"
    assert doc["point_mass"]["signals"] == {"p": 2, "v": 2} and doc["point_mass"]["valid"] is True
    for arm in ("iiwa", "panda"):  # the URDF arms of issue 10 are listed, valid, packaged
        assert doc[arm]["valid"] is True and doc[arm]["from"] == "packaged"
    r = run("robots")
    assert r.exit_code == 0 and "pm2" in r.output and "from" in r.output  # the table's column of origins


def test_check_and_monitor_start_without_torch() -> None:
    """Fast start: the robot-free check and monitor never import torch (it costs ~1.7 s here)."""
    probe = ("import sys, runpy; sys.argv = ['stlctl'] + sys.argv[1:]\n"
             "try:\n    runpy.run_module('stlctl', run_name='__main__')\n"
             "except SystemExit as e:\n    code = e.code\n"
             "print('TORCH' if 'torch' in sys.modules else 'NO-TORCH')")
    for args in (["check", EX / "temperature.stl"],
                 ["monitor", EX / "planar_reach.stl", EX / "planar_arc.csv", EX / "planar_straight.csv", "--json"]):
        t0 = time.perf_counter()
        res = subprocess.run([sys.executable, "-c", probe, *map(str, args)], capture_output=True, text=True,
                             timeout=60, env={**os.environ, "OMP_NUM_THREADS": "1"})
        wall = time.perf_counter() - t0
        assert res.stdout.strip().endswith("NO-TORCH"), res.stdout[-500:] + res.stderr[-2000:]
        assert wall < 10  # the <= 1 s goal is measured by benchmarks/startup.py, not on a shared CI box


TINY = ["--set", "n_init_runs=8", "--set", "runs_per_cycle=2", "--set", "eval_episodes=4",
        "--set", "model.max_epochs=5", "--set", "policy.layers=1", "--set", "policy.width=8",
        "--set", "improve.n_rollouts=16", "--set", "improve.max_iterations=5", "--set", "improve.min_iterations=1",
        "--set", "improve.val_size=8", "--set", "improve.val_every=1"]


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    run_dir = tmp_path_factory.mktemp("scripting") / "run"
    r = run("train", "point_mass_reach", "--robot", "point_mass", "--run", run_dir, "--cycles", "1", "--seed", "1",
            *TINY)
    assert r.exit_code == 0, r.output
    (run_dir / "train_output.txt").write_text(r.output)
    return run_dir


def test_training_is_visible_without_a_terminal(tiny_run: Path) -> None:
    """Plain progress lines (not a TTY here), curves in metrics.jsonl and a learning-curve PNG per cycle."""
    text = (tiny_run / "train_output.txt").read_text()
    lines = [ln for ln in text.splitlines() if ln.startswith("[")]
    for phase in ("initial data", "cycle 1: model", "cycle 1: policy", "cycle 1: evaluate"):
        assert any(phase in ln and ": start" in ln for ln in lines), phase
        assert any(phase in ln and ": done " in ln for ln in lines), phase
    assert any("cycle 1: model" in ln and "loss " in ln and "held-out " in ln for ln in lines)
    assert any("cycle 1: policy" in ln and "objective " in ln for ln in lines)
    events = [json.loads(ln) for ln in (tiny_run / "metrics.jsonl").read_text().splitlines()]
    model = next(e for e in events if e["event"] == "model_curve")
    policy = next(e for e in events if e["event"] == "policy_curve")
    n_epochs = next(e for e in events if e["event"] == "model")["epochs"]
    assert len(model["train_loss"]) == len(model["val_loss"]) == n_epochs and n_epochs >= 1
    assert 1 <= len(policy["objective"]) <= 5                  # improve.max_iterations=5
    png = tiny_run / "plots" / "cycle001_learning.png"
    assert png.is_file() and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"



def test_eval_out_keeps_episodes_that_monitor_reads_back(tiny_run: Path, tmp_path: Path) -> None:
    out_dir = tmp_path / "ev"
    r = run("eval", tiny_run, "--episodes", "3", "--out", out_dir, "--json")
    assert r.exit_code == 0, r.output
    summary = json.loads(r.stdout)
    doc = json.loads((out_dir / "episodes.json").read_text())
    assert set(doc["modes"]) == {"cbf", "no_cbf"} and doc["horizon"] == 20
    for mode, rows in doc["modes"].items():
        assert len(rows) == 3
        n_ok = sum(row["satisfied"] for row in rows)
        assert summary[mode]["success_rate"] == pytest.approx(n_ok / 3)
        for row in rows:
            assert len(row["x0"]) == 4 and -1.6 <= row["x0"][0] <= -1.2
            assert set(row) >= {"robustness", "unsafe", "estop_step", "corrected_steps", "max_correction"}
            csv = out_dir / row["csv"]
            back = json.loads(run("monitor", tiny_run / "spec.stl", csv, "--json").stdout)[0]
            assert back["samples"] == 21
            assert back["robustness"] == pytest.approx(row["robustness"], abs=1e-9)
        if mode == "no_cbf":
            assert all(row["filter_steps"] == 0 for row in rows)
    r = run("report", tiny_run, "--episodes", out_dir)
    assert r.exit_code == 0, r.output
    n_failed = sum(not row["satisfied"] for rows in doc["modes"].values() for row in rows)
    assert f"failed episodes in {out_dir}: {n_failed}" in r.output
    rj = json.loads(run("report", tiny_run, "--episodes", out_dir, "--json").stdout)
    assert len(rj["failed_episodes"]) == n_failed
    assert rj["runs"][0]["seed"] == 1 and rj["runs"][0]["cycles"][0]["cycle"] == 1
    assert run("report", tiny_run, "--episodes", tmp_path / "nothing").exit_code == 1


def test_eval_out_and_report_episodes_refuse_bad_input(tiny_run: Path, tmp_path: Path) -> None:
    """--out through a file, --episodes 0 with --out (refused without it), a damaged episodes.json:
    one error line each (they were tracebacks, or an evaluation of the run's default size)."""
    (tmp_path / "a_file").write_text("mine")
    for args, needle in ((["--out", tmp_path / "a_file" / "sub"], "cannot create it"),
                         (["--out", tmp_path / "ev", "--episodes", "0"], "--episodes must be at least 1")):
        r = run("eval", tiny_run, *args)
        assert r.exit_code == 1 and needle in r.output and "Traceback" not in r.output, r.output
        assert "evaluate" not in r.output  # refused before any work
    for doc in ("[]", '{"modes": []}', '{"modes": {"cbf": [1]}}', '{"modes": {"cbf": [{"episode": 0}]}}'):
        (tmp_path / "bad").mkdir(exist_ok=True)
        (tmp_path / "bad" / "episodes.json").write_text(doc)
        for extra in ([], ["--json"]):
            r = run("report", tiny_run, "--episodes", tmp_path / "bad", *extra)
            assert r.exit_code == 1 and "not the episodes of stlctl eval --out" in r.output, (doc, r.output)


def test_eval_out_where_one_may_not_write(tiny_run: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """--out in a folder one may not write (as root nothing is refused, so mkdir refuses here): one line,
    before the evaluation."""
    import errno

    def refuse(self: Path, *args: object, **kwargs: object) -> None:
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", refuse)
    r = run("eval", tiny_run, "--out", tmp_path / "ev")
    monkeypatch.undo()
    assert r.exit_code == 1 and "cannot create it (Permission denied)" in r.output, r.output
    assert "evaluate" not in r.output and "Traceback" not in r.output


def test_settings_and_eval_json_are_strict(tiny_run: Path) -> None:
    r = run("settings", "--robot", "point_mass", "--json")
    assert r.exit_code == 0, r.output
    rows = json.loads(r.stdout)
    assert any(row["key"] == "improve.n_rollouts" for row in rows)
    assert "Infinity" not in r.stdout and "NaN" not in r.stdout


def test_collect_needs_no_spec_for_an_existing_run(tiny_run: Path, tmp_path: Path) -> None:
    n_before = len(list((tiny_run / "data").iterdir()))
    r = run("collect", "--run", tiny_run)
    assert r.exit_code == 0, r.output
    assert f"{n_before} system runs" in r.output.replace("\n", "")   # a finished cycle: nothing to collect
    r = run("collect", "--run", tmp_path / "new", "--robot", "point_mass")
    assert r.exit_code == 1 and "a new run needs a SPEC" in r.output
    # options that make a new run are refused for an existing one, not ignored (--seed 5 --set runs_per_cycle=7
    # collected the run's own 2 runs with its own seed); its own spec, by path or name, is fine
    from stlctl.resources import find_spec

    other = find_spec("reach_avoid")
    for args, needle in ((["--seed", "5", "--set", "runs_per_cycle=7"], "no --seed, --set"),
                         (["--robot", "unicycle"], "no --robot"), (["--preset", "lean"], "no --preset"),
                         ([other], f"no SPEC {other}")):
        r = run("collect", "--run", tiny_run, *args)
        assert r.exit_code == 1 and "is an existing run" in r.output and needle in r.output, r.output
    assert len(list((tiny_run / "data").iterdir())) == n_before
    assert run("collect", "point_mass_reach", "--run", tiny_run).exit_code == 0


def test_specs_lists_names_with_their_origin(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "specs").mkdir()
    (tmp_path / "specs" / "point_mass_reach.stl").write_text("task = F[0, 2] (x >= 1)")   # shadows the packaged
    monkeypatch.chdir(tmp_path)
    doc = {d["name"]: d for d in json.loads(run("specs", "--json").stdout)}
    assert doc["point_mass_reach"]["from"] == "./specs"
    assert doc["examples/temperature"]["from"] == "packaged"
    r = run("check", "point_mass_reach", "--json")                 # the local one wins
    assert r.exit_code == 0 and json.loads(r.stdout)["horizon"] == 2


def test_resume_extends_a_finished_run_and_refuses_other_options(tiny_run: Path, tmp_path: Path) -> None:
    import shutil

    import yaml

    run_dir = tmp_path / "run"
    shutil.copytree(tiny_run, run_dir)
    r = run("train", "--resume", run_dir, "--seed", "3", "--set", "cbf.alpha=0.5")
    assert r.exit_code == 1 and "takes only --cycles" in r.output and "--seed, --set" in r.output
    r = run("train", "--resume", run_dir, "--cycles", "0")
    assert r.exit_code == 1 and "can extend a run, not shorten it" in r.output
    n_data = len(list((run_dir / "data").iterdir()))
    r = run("train", "--resume", run_dir, "--cycles", "2")
    assert r.exit_code == 0, r.output
    assert yaml.safe_load((run_dir / "config.yaml").read_text())["train"]["cycles"] == 2
    assert (run_dir / "cycles" / "002" / "eval.json").is_file()
    assert len(list((run_dir / "data").iterdir())) == n_data + 2      # cycle 1's collect (runs_per_cycle=2)
    r = run("train", "--resume", run_dir)                             # nothing left: a no-op, not an error
    assert r.exit_code == 0, r.output
