"""docs/robots.md's Python examples (the Gymnasium section) run as written, as a user runs them: in a
directory outside the repository holding docs/examples/two_link's files, with an installed stlctl
(no ./specs or ./robots there), and print what the page shows."""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "robots.md"


def gym_blocks() -> list[tuple[str, str | None]]:
    """``(python code, the plain block printed after it or None)`` of the page's Gymnasium section."""
    section = DOC.read_text().split("## Gymnasium", 1)[1]
    blocks = re.findall(r"```(\w*)\n(.*?)```", section, flags=re.S)
    out = []
    for i, (lang, code) in enumerate(blocks):
        if lang == "python":
            nxt = blocks[i + 1] if i + 1 < len(blocks) else None
            out.append((code, nxt[1] if nxt is not None and nxt[0] == "" else None))
    return out


def test_the_section_has_its_examples() -> None:
    assert len(gym_blocks()) == 2 and gym_blocks()[1][1] is not None


@pytest.mark.parametrize("index", [0, 1])
def test_gym_examples_run_outside_the_repository(index: int, tmp_path: Path) -> None:
    pytest.importorskip("gymnasium")
    for f in (ROOT / "docs" / "examples" / "two_link").iterdir():
        if f.suffix in (".py", ".yaml", ".stl"):
            shutil.copy(f, tmp_path / f.name)
    code, printed = gym_blocks()[index]
    (tmp_path / "example.py").write_text(code)
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "STLCTL_SPECS", "STLCTL_ROBOTS")}
    env["OMP_NUM_THREADS"] = "1"
    r = subprocess.run([sys.executable, "example.py"], cwd=tmp_path, env=env, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr[-2000:]
    if printed is not None:
        assert r.stdout.strip() == printed.strip()


def test_a_repository_spec_path_run_elsewhere_names_the_spec(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import stlctl

    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("STLCTL_SPECS", raising=False)
    for path, name in (("specs/reach_avoid.stl", "reach_avoid"), ("reach_avoid.stl", "reach_avoid"),
                       ("specs/examples/temperature.stl", "examples/temperature")):
        with pytest.raises(stlctl.UserError, match=f"(?s)no such spec file.*a spec named '{name}' exists"):
            stlctl.load_spec(path)
    with pytest.raises(stlctl.UserError) as exc:
        stlctl.load_spec("specs/not_a_spec_anywhere.stl")
    assert "a spec named" not in str(exc.value)


def test_the_two_link_check_output_is_what_the_page_shows(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """The page's ``stlctl check two_link_reach.stl --robot two_link.yaml`` block, from a folder holding the
    example's files (the tree's horizon notes had been left out of it)."""
    from typer.testing import CliRunner

    from stlctl.cli.app import app

    for f in (ROOT / "docs" / "examples" / "two_link").iterdir():
        shutil.copy(f, tmp_path / f.name)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("COLUMNS", "80")
    r = CliRunner().invoke(app, ["check", "two_link_reach.stl", "--robot", "two_link.yaml"])
    assert r.exit_code == 0, r.output
    text = DOC.read_text()
    start = text.index("$ stlctl check two_link_reach.stl --robot two_link.yaml\n")
    shown = text[start:text.index("$ stlctl robots show", start)].splitlines()[1:]
    assert [ln.rstrip() for ln in r.output.strip().splitlines()] == [ln.rstrip() for ln in shown]
