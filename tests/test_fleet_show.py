"""``stlctl robots show FLEET --spec NAME``: a packaged spec by name, as ``check`` and ``train`` take it.

Was: ``firefighting12: error: no such spec file`` with the hint "a spec named 'firefighting12' exists
(packaged): give its name, not a path", the name that had been given."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
from typer.testing import CliRunner

from stlctl.cli import app


@pytest.mark.parametrize("fleet", ["firefighting6", "firefighting12"])
def test_a_fleet_scene_with_its_packaged_spec_by_name(tmp_path: Path, monkeypatch: pytest.MonkeyPatch,
                                                      fleet: str) -> None:
    monkeypatch.chdir(tmp_path)  # no file of that name here: the name must be looked up
    r = CliRunner().invoke(app, ["robots", "show", fleet, "--spec", fleet, "--out", "s.png", "--width", "96",
                                 "--height", "72"])
    assert r.exit_code == 0, r.output
    assert (tmp_path / "s.png").read_bytes()[:4] == b"\x89PNG" and os.path.getsize(tmp_path / "s.png") > 100
