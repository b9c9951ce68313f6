"""A user's own robot, end to end, as a user runs it: docs/examples/two_link (a planar two-link arm
in the user's file ``two_link.py``, its descriptor and a spec) copied into a directory outside the
repository, and the installed ``stlctl`` console script run there as a subprocess.

Nothing here imports the user's module: stlctl finds ``two_link:TwoLinkArm`` next to the YAML.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
EXAMPLE = ROOT / "docs" / "examples" / "two_link"
TINY = ["--set", "n_init_runs=12", "--set", "eval_episodes=6", "--set", "eval_workers=1",
        "--set", "model.hidden=[32, 32]", "--set", "model.max_epochs=40", "--set", "policy.layers=1",
        "--set", "policy.width=16", "--set", "improve.n_rollouts=16", "--set", "improve.max_iterations=15",
        "--set", "improve.val_size=16"]


def stlctl() -> str:
    """The console script of the environment running the tests (``.venv/bin/stlctl``)."""
    script = Path(sys.executable).parent / "stlctl"
    found = str(script) if script.exists() else shutil.which("stlctl")
    if found is None:
        pytest.skip("the stlctl console script is not installed")
    return found


def sh(args: list[str], cwd: Path, timeout: float = 120) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}  # only what a user's shell has
    env["OMP_NUM_THREADS"] = "1"
    env["COLUMNS"] = "250"  # rich tables: no wrapped cells
    return subprocess.run([stlctl(), *args], cwd=cwd, env=env, capture_output=True, text=True, timeout=timeout)


@pytest.fixture()
def user_dir(tmp_path: Path) -> Path:
    for name in ("two_link.py", "two_link.yaml", "two_link_reach.stl"):
        shutil.copy(EXAMPLE / name, tmp_path / name)
    assert not tmp_path.resolve().is_relative_to(ROOT)
    return tmp_path


def test_check_and_show_a_users_robot(user_dir: Path) -> None:
    r = sh(["check", "two_link_reach.stl", "--robot", "two_link.yaml"], user_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    assert "horizon: 35 steps = 3.5 s at dt = 0.1 s" in r.stdout
    assert "tip not in obs" in r.stdout and "convex quadratic" in r.stdout
    r = sh(["robots", "show", "two_link.yaml", "--spec", "two_link_reach.stl", "--out", "scene.png",
            "--width", "320", "--height", "240"], user_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    assert (user_dir / "scene.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_a_users_robot_in_a_project_robots_dir_is_found_by_name(user_dir: Path) -> None:
    (user_dir / "robots").mkdir()
    for name in ("two_link.py", "two_link.yaml"):
        shutil.move(user_dir / name, user_dir / "robots" / name)
    r = sh(["robots"], user_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    row = next(ln for ln in r.stdout.splitlines() if "two_link" in ln)
    assert "two_link:TwoLinkArm" in row and "invalid" not in row
    r = sh(["check", "two_link_reach.stl", "--robot", "two_link"], user_dir)
    assert r.returncode == 0 and "signals: q (2), tip (2)" in r.stdout, r.stdout + r.stderr


def test_a_broken_user_module_is_one_line_without_traceback(user_dir: Path) -> None:
    (user_dir / "two_link.py").write_text("import numpy as np\nimport not_installed_anywhere\n")
    r = sh(["check", "two_link_reach.stl", "--robot", "two_link.yaml"], user_dir)
    assert r.returncode == 1
    assert "Traceback" not in r.stdout + r.stderr
    lines = [ln for ln in r.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, r.stderr
    assert "two_link.yaml: system: importing module 'two_link' failed: ModuleNotFoundError: No module named " \
           "'not_installed_anywhere'" in lines[0]


@pytest.mark.slow
def test_train_a_users_robot_from_outside_the_repo(user_dir: Path) -> None:
    r = sh(["train", "two_link_reach.stl", "--robot", "two_link.yaml", "--cycles", "1", "--seed", "0",
            "--run", "run", *TINY], user_dir, timeout=240)
    assert r.returncode == 0, r.stdout + r.stderr
    res = json.loads((user_dir / "run" / "cycles" / "001" / "eval.json").read_text())
    assert res["system_runs"] == 12
    for mode in ("cbf", "no_cbf"):
        assert 0.0 <= res[mode]["success_rate"] <= 1.0 and res[mode]["episodes"] == 6
    assert (user_dir / "run" / "report.md").exists()
    # the run keeps the user's code beside its descriptor copy: evaluating it later needs nothing else
    (user_dir / "two_link.py").unlink()
    assert (user_dir / "run" / "two_link.py").read_text() == (EXAMPLE / "two_link.py").read_text()
    r = sh(["eval", "run", "--episodes", "2", "--json"], user_dir)
    assert r.returncode == 0, r.stdout + r.stderr
    assert json.loads(r.stdout)["cbf"]["success_rate"] in (0.0, 0.5, 1.0)
