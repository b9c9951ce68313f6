"""``stlctl robots show``: image sizes and ``--out`` paths it cannot use are one error line (exit 1)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest


def _show(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "stlctl", "robots", "show", *args], capture_output=True, text=True,
                          timeout=120, cwd=cwd)


@pytest.mark.parametrize("args, message", [
    (["panda", "--width", "-5"], "--width must be 16 to 8192 pixels, got -5"),      # PyBullet aborted: exit 134
    (["unicycle", "--width", "0"], "--width must be 16 to 8192 pixels, got 0"),      # ZeroDivision / PIL: exit 70
    (["unicycle", "--height", "100000"], "--height must be 16 to 8192 pixels"),
    (["unicycle", "--out", "."], ". is a folder: give the PNG file to write"),       # ValueError: exit 70
    (["unicycle", "--out", "f.txt/scene.png"], "f.txt is a file, not a folder"),     # FileExistsError: exit 70
    (["point_mass"], "point_mass.yaml: system PointMass cannot render"),           # said "cannot render" twice
])
def test_bad_sizes_and_paths_are_one_line(tmp_path: Path, args: list[str], message: str) -> None:
    (tmp_path / "f.txt").write_text("x")
    res = _show(*args, cwd=tmp_path)
    assert res.returncode == 1, res.stderr[-2000:]
    assert message in res.stderr and "Traceback" not in res.stderr and len(res.stderr.strip().splitlines()) == 1
    assert res.stderr.count("cannot render") <= 1


def test_a_new_folder_on_the_way_is_created(tmp_path: Path) -> None:
    res = _show("unicycle", "--out", "new/scene.png", "--width", "64", "--height", "48", cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-2000:]
    assert (tmp_path / "new" / "scene.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
