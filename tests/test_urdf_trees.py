"""URDFs whose links do not form one tree. A loop apart from the root (c -> d -> c beside a -> b) passed
the count of roots and children: PyBullet loaded the file without the loop, and building the arm
ended in a KeyError traceback (exit 70). Each case is now one error naming the links."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from stlctl.cli import app
from stlctl.robots.urdf import UrdfError, parse_urdf


def _joint(name: str, parent: str, child: str) -> str:
    return f'<joint name="{name}" type="continuous"><parent link="{parent}"/><child link="{child}"/></joint>'


def _urdf(tmp_path: Path, links: str, joints: list[tuple[str, str, str]]) -> Path:
    path = tmp_path / "arm.urdf"
    body = "".join(f'<link name="{n}"/>' for n in links) + "".join(_joint(*j) for j in joints)
    path.write_text(f'<?xml version="1.0"?><robot name="x">{body}</robot>')
    return path


@pytest.mark.parametrize("links, joints, expected", [
    ("abcd", [("j1", "a", "b"), ("j2", "c", "d"), ("j3", "d", "c")],
     "links 'c', 'd' are not connected to the root link 'a' (their joints form a loop)"),
    ("ab", [("j", "a", "b"), ("k", "b", "b")], "link 'b' is the child of joints 'j', 'k'"),
    ("abc", [("j", "a", "b"), ("k", "c", "b")], "link 'b' is the child of joints 'j', 'k'"),
    ("abcd", [("j", "a", "b"), ("k", "c", "d")], "2 links are no joint's child (a, c)"),
    ("ab", [("j", "a", "b"), ("k", "b", "a")], "every link is some joint's child (the joints form a loop)"),
])
def test_not_a_tree(tmp_path, links, joints, expected):
    path = _urdf(tmp_path, links, joints)
    with pytest.raises(UrdfError, match="the links do not form one tree|not connected|the child of joints") as info:
        parse_urdf(path)
    assert expected in str(info.value)


def test_a_tree_with_branches_parses(tmp_path):
    joints = [("j1", "a", "b"), ("j2", "b", "c"), ("j3", "a", "d"), ("j4", "d", "e")]
    model = parse_urdf(_urdf(tmp_path, "abcde", joints))
    assert model.root == "a" and [j.name for j in model.chain_to("e")] == ["j3", "j4"]


def test_a_detached_loop_is_a_descriptor_error_not_a_traceback(tmp_path):
    urdf = _urdf(tmp_path, "abcd", [("j1", "a", "b"), ("j2", "c", "d"), ("j3", "d", "c")])
    descriptor = tmp_path / "arm.yaml"
    descriptor.write_text(yaml.safe_dump({
        "system": "urdf", "urdf": urdf.name, "joints": ["j1"], "dt": 0.1, "state": ["q", "dq"],
        "controls": {"u": {"low": -1, "high": 1}}, "init": {"low": [0, 0], "high": [0, 0]},
        "signals": {"q": {"slice": [0, 1]}}}))
    spec = tmp_path / "s.stl"
    spec.write_text("task = G[0, 2] (q >= -10)\n")
    r = CliRunner().invoke(app, ["check", str(spec), "--robot", str(descriptor)])
    assert r.exit_code == 1, r.output
    assert f"{descriptor}: urdf: {urdf}: links 'c', 'd' are not connected to the root link 'a'" in r.output
