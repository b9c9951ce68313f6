"""Re-running ``stlctl sweep`` on a folder, and inputs the first sweep tests never tried.

- A trial name keeps only each grid key's last part (``improve.lr=0.02`` and ``model.lr=0.02`` are both
  ``lr-0.02``): a re-run planning another setting under a started trial's name was skipped as "already
  done" and the manifest then named the other setting, so the report put one setting's run under the
  other's. It is refused now.
- A folder whose manifest never got a trial started (Ray missing or unreachable, Ctrl-C while Ray
  started) no longer locks in its first ``--set`` values.
- ``--seeds 0-99999999999`` filled the memory (no error); a bad YAML ``--grid``/``--set`` value was a
  five-line message; ``--grid k=8,8`` blamed the spec names.
- The report wrote grid points in Python's spelling (``True``, ``None``), not as the sweep prints them.
- ``stlctl report RUN SWEEP_DIR`` said the sweep folder "is incomplete: config.yaml is missing".
- A new installation (the packaged descriptor and specs at another path) made a sweep folder unresumable.
"""

from __future__ import annotations

import csv
import json
import shutil
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.loop.sweep import SweepError, open_manifest, parse_grid, parse_seeds, plan_trials, save_manifest

REPO = Path(__file__).resolve().parents[1]


def _sweep(out: Path, *args: str):
    return CliRunner().invoke(app, ["sweep", "point_mass_reach", "--robot", "point_mass", "--backend", "local",
                                    "--out", str(out), *args])


def test_another_setting_under_a_started_trials_name_is_refused(tmp_path: Path) -> None:
    from stlctl.api.sweep import plan_sweep

    out = tmp_path / "sw"
    trials, robot = plan_sweep(["point_mass_reach"], "point_mass", "0", ["improve.lr=0.02"])
    save_manifest(out, open_manifest(out, robot, {"eval_workers": 1}, trials))
    (out / trials[0].name).mkdir()  # the trial has started (its run directory exists)
    before = (out / "sweep.json").read_text()
    r = _sweep(out, "--grid", "model.lr=0.02")
    assert r.exit_code == 1, r.output
    assert f"{out / trials[0].name} was trained with spec" in r.output and "use another --out" in r.output
    assert "Traceback" not in r.output and r.output.count("error:") == 1
    assert (out / "sweep.json").read_text() == before          # the manifest still names improve.lr
    doc = open_manifest(out, robot, {"eval_workers": 1}, trials)  # the same plan again is fine
    assert doc["trials"][trials[0].name]["grid"] == {"improve.lr": 0.02}


def test_a_folder_where_no_trial_started_takes_new_settings(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setitem(sys.modules, "ray", None)  # import ray -> ImportError, after the manifest was written
    out = tmp_path / "sw"
    for cycles in ("1", "2"):
        r = CliRunner().invoke(app, ["sweep", "point_mass_reach", "--robot", "point_mass", "--cycles", cycles,
                                     "--out", str(out)])
        assert r.exit_code == 1 and "pip install 'stlctl[ray]'" in r.output, r.output  # not "use another --out"
    assert json.loads((out / "sweep.json").read_text())["settings"]["cycles"] == 2


def test_seeds_and_grid_inputs() -> None:
    assert parse_seeds(" 0 - 3 ,7") == [0, 1, 2, 3, 7]
    with pytest.raises(SweepError, match="at most 100000 in one sweep"):
        parse_seeds("0-99999999999")                          # was: the set filled the memory
    with pytest.raises(SweepError, match=r"the value 8 is given twice"):
        parse_grid(["policy.width=8,8"])
    with pytest.raises(SweepError, match=r"the value 0.001 is given twice"):
        parse_grid(["improve.lr=1e-3,0.001"])
    with pytest.raises(SweepError) as exc:
        parse_grid(["model.hidden=[8"])
    assert "\n" not in str(exc.value) and "expected ',' or ']'" in str(exc.value)
    assert plan_trials(["/s.stl"], [0], parse_grid(["eval_overlap=true,false"]))[0].point() == "eval_overlap=true"


def test_a_bad_yaml_set_value_is_one_line() -> None:
    r = CliRunner().invoke(app, ["settings", "--robot", "point_mass", "--set", "model.hidden=[8"])
    assert r.exit_code == 1 and len(r.output.strip().splitlines()) == 1, r.output
    assert "model.hidden" in r.output and "expected ',' or ']'" in r.output


def test_the_report_spells_grid_points_as_the_sweep_does(tmp_path: Path) -> None:
    from stlctl.loop.sweep import Trial

    out = tmp_path / "sw"
    trial = Trial("ffD__eval_overlap-true__s0", "/x/ffD.stl", 0, {"eval_overlap": True, "policy.init": None})
    save_manifest(out, open_manifest(out, "/x/firefighting.yaml", {}, [trial]))
    run = out / trial.name  # a finished trial: a shipped run's results plus the files a run directory has
    shutil.copytree(REPO / "docs" / "runs" / "ffD_s0", run)
    for name in ("spec.stl", "robot.yaml", "state.json"):
        (run / name).write_text("{}" if name == "state.json" else "")
    r = CliRunner().invoke(app, ["report", str(out)])
    assert r.exit_code == 0, r.output
    assert "grid point eval_overlap=true,policy.init=null (seeds 0)" in r.output
    rows = list(csv.DictReader((out / "sweep_report.csv").open()))
    assert rows and {row["grid_point"] for row in rows} == {"eval_overlap=true,policy.init=null"}


def test_a_sweep_folder_among_run_directories_is_said_to_be_one(tmp_path: Path) -> None:
    from stlctl.loop.sweep import Trial

    out = tmp_path / "sw"
    save_manifest(out, open_manifest(out, "/x/unicycle.yaml", {}, [Trial("s__s0", "/x/s.stl", 0)]))
    r = CliRunner().invoke(app, ["report", str(REPO / "docs" / "runs" / "ffD_s0"), str(out)])
    assert r.exit_code == 1 and f"{out} is a sweep folder: report it alone" in r.output, r.output  # was: incomplete


def test_the_same_spec_at_another_path_is_the_same_trial(tmp_path: Path) -> None:
    from stlctl.loop.sweep import Trial

    old, new, other = tmp_path / "a" / "s.stl", tmp_path / "b" / "s.stl", tmp_path / "c" / "s.stl"
    for f, text in ((old, "spec one"), (new, "spec one"), (other, "spec two")):
        f.parent.mkdir()
        f.write_text(text)
    out = tmp_path / "sw"
    save_manifest(out, open_manifest(out, "r.yaml", {}, [Trial("s__s0", str(old), 0)]))
    (out / "s__s0").mkdir()
    (out / "s__s0" / "spec.stl").write_text("spec one")  # the run's own copy of its spec
    doc = open_manifest(out, "r.yaml", {}, [Trial("s__s0", str(new), 0)])  # a new installation: resumable
    assert doc["trials"]["s__s0"]["spec"] == str(new)
    with pytest.raises(SweepError, match="was trained with spec"):
        open_manifest(out, "r.yaml", {}, [Trial("s__s0", str(other), 0)])  # another spec of that name


@pytest.mark.parametrize("entry", [5, {"spec": 3, "seed": 0}, {"spec": "/s.stl", "seed": 0, "grid": [1]},
                                   {"spec": "/s.stl", "seed": "a"}, {}])
def test_a_damaged_manifest_entry_is_one_line(tmp_path: Path, entry: object) -> None:
    (tmp_path / "sweep.json").write_text(json.dumps({"robot": "r", "settings": {}, "trials": {"x": entry}}))
    (tmp_path / "x").mkdir()
    for args in (["report", str(tmp_path)], ["sweep", "point_mass_reach", "--robot", "point_mass", "--backend",
                                            "local", "--seeds", "0", "--out", str(tmp_path)]):
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 1 and "trial 'x' is not a trial entry" in r.output, r.output  # was: exit 70


def test_the_same_robot_descriptor_at_another_path_is_the_same_sweep(tmp_path: Path) -> None:
    from stlctl.loop.sweep import Trial

    old, new, other = tmp_path / "old.yaml", tmp_path / "new.yaml", tmp_path / "other.yaml"
    old.write_text("name: r\n")
    new.write_text("name: r\n")
    other.write_text("name: q\n")
    out, trials = tmp_path / "sw", [Trial("s__s0", "/s.stl", 0)]
    save_manifest(out, open_manifest(out, str(old), {}, trials))
    (out / "s__s0").mkdir()
    (out / "s__s0" / "robot.yaml").write_text("name: r\n")  # the run's own copy of its descriptor
    assert open_manifest(out, str(new), {}, trials)["robot"] == str(new)  # was: "use another --out"
    with pytest.raises(SweepError, match="use another --out"):
        open_manifest(out, str(other), {}, trials)
