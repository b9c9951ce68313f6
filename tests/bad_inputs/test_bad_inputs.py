"""The bad-input corpus of issue 12: every file or option here is wrong, and stlctl must say so in
one message that names the file (with line:col or key where there is one), exit 1 (or 2 for a
command-line usage error), print no traceback, and take under 10 s.

* ``specs/*.stl``: each file's first lines say what it expects: ``# args: ...`` (extra options of
  ``stlctl check``) and ``# expect: LOC | NEEDLE`` (the message contains ``specs/NAME.stl`` + LOC,
  e.g. ``:3:17``, and NEEDLE).
* ``cases.yaml``: everything else (CSV traces, descriptors, run directories, option values), as
  ``{id, argv, expect: [substrings], absent: [substrings], exit: [codes], run: MUTATION, subprocess: bool}``
  (``make_corpus.py`` writes them and the data files).

Most cases run the CLI in-process (typer's CliRunner: about 50 ms each); those marked
``subprocess: true`` run the installed ``stlctl`` script, as a user would.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pytest
import yaml

HERE = Path(__file__).resolve().parent
SPECS = sorted((HERE / "specs").glob("*.stl"))
CASES = yaml.safe_load((HERE / "cases.yaml").read_text()) if (HERE / "cases.yaml").exists() else []
LIMIT_S = 10.0


def spec_case(path: Path) -> tuple[list[str], list[str]]:
    """``(argv, expected substrings)`` of a spec file from its header comments."""
    head = path.read_bytes()[:400].decode("utf-8", "replace")
    args = re.search(r"^# args: (.*)$", head, re.M)
    expect = re.search(r"^# expect: ([^|\n]*)\|?(.*)$", head, re.M)
    rel = f"specs/{path.name}"
    loc = expect.group(1).strip() if expect else ""
    needles = [rel + (loc if loc.startswith(":") and len(loc) > 1 else "")]
    if expect and expect.group(2).strip():
        needles.append(expect.group(2).strip())
    return ["check", rel, *(args.group(1).split() if args else [])], needles


def invoke(argv: list[str], use_subprocess: bool) -> tuple[int, str]:
    if use_subprocess:
        exe = Path(sys.executable).parent / "stlctl"
        r = subprocess.run([str(exe), *argv], capture_output=True, text=True, timeout=60,
                           env={**os.environ, "OMP_NUM_THREADS": "1", "COLUMNS": "200"})
        return r.returncode, r.stdout + r.stderr
    from typer.testing import CliRunner

    from stlctl.cli import app

    r = CliRunner().invoke(app, argv, env={"COLUMNS": "200"})
    out = r.output
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        import traceback

        out += "".join(traceback.format_exception(r.exception))
    return r.exit_code, out


def check_result(code: int, out: str, needles: list[str], exits: list[int], took: float) -> None:
    assert code in exits, f"exit {code} (expected {exits}):\n{out}"
    assert "Traceback" not in out, out
    flat = " ".join(out.split())  # rich wraps long lines
    for n in needles:
        assert n in out or " ".join(n.split()) in flat, f"{n!r} not in:\n{out}"
    assert took < LIMIT_S, f"took {took:.1f} s"


@pytest.fixture(scope="module", autouse=True)
def warm() -> None:
    """Import what the commands import, once, so the 10 s limit times each case, not the imports."""
    import torch  # noqa: F401

    import stlctl.api.training  # noqa: F401
    import stlctl.cli  # noqa: F401
    import stlctl.monitor  # noqa: F401


@pytest.fixture
def corpus(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the corpus as the working directory, so messages name files relative to it."""
    work = tmp_path / "corpus"
    shutil.copytree(HERE, work, symlinks=True, ignore=shutil.ignore_patterns("__pycache__", "*.py"))
    monkeypatch.chdir(work)
    return work


@pytest.mark.parametrize("path", SPECS, ids=[p.stem for p in SPECS])
def test_bad_spec(corpus: Path, path: Path) -> None:
    argv, needles = spec_case(path)
    t = time.perf_counter()
    code, out = invoke(argv, False)
    check_result(code, out, needles, [1], time.perf_counter() - t)


# ---------------------------------------------------------------- cases.yaml
TINY = ["--seed", "1", *[x for kv in ("n_init_runs=3", "runs_per_cycle=2", "eval_episodes=2", "eval_workers=1",
                                      "model.hidden=[16]", "model.max_epochs=3", "policy.layers=1", "policy.width=8",
                                      "improve.n_rollouts=4", "improve.max_iterations=2", "improve.min_iterations=1",
                                      "improve.val_size=4", "improve.val_every=1") for x in ("--set", kv)]]


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished one-cycle run with tiny settings, made once (about 10 s), copied per case."""
    from stlctl.runlock import release

    run = tmp_path_factory.mktemp("bad_inputs") / "tiny"
    code, out = invoke(["train", str(HERE.parents[1] / "specs" / "reach_avoid.stl"), "--robot", "unicycle",
                        "--run", str(run), "--cycles", "1", *TINY], False)
    assert code == 0, out
    release(run)
    return run


@pytest.fixture(scope="module")
def long_csv(tmp_path_factory: pytest.TempPathFactory) -> Path:
    import numpy as np

    p = tmp_path_factory.mktemp("long") / "long.csv"
    t = np.arange(200_001) * 0.1
    np.savetxt(p, np.stack([t, 0.5 + 0.4 * np.sin(t)], 1), delimiter=",", header="t,x", comments="", fmt="%.6g")
    return p


def mutate(run: Path, path: str | None, content: str | None, outside: Path) -> None:
    """Damage one file of a run directory as the case says."""
    if path is None:
        return
    target = run / path
    if content is None:
        target.unlink()
    elif content == "BINARY":
        target.write_bytes(bytes(range(256)) * 4)
    elif content == "TRUNCATE":
        data = target.read_bytes()
        target.write_bytes(data[: len(data) // 2])
    elif content == "PICKLE":  # a checkpoint holding a non-tensor object (loading it would need weights_only=False)
        import datetime

        import torch

        torch.save({"kind": "LSTMPolicy", "when": datetime.datetime(2020, 1, 1)}, target)
    elif content == "SYMLINK":
        if target.is_dir():
            shutil.rmtree(target)
        elif target.exists():
            target.unlink()
        outside.mkdir(exist_ok=True)
        target.symlink_to(outside if "." not in target.name else outside / target.name)
    else:
        target.write_text(content)


@pytest.mark.parametrize("case", CASES, ids=[c["id"] for c in CASES])
def test_bad_case(corpus: Path, case: dict, request: pytest.FixtureRequest) -> None:
    from stlctl.runlock import release

    argv = list(case["argv"])
    needles = list(case["expect"])
    run = None
    if "run" in case:
        run = corpus / "RUN"
        shutil.copytree(request.getfixturevalue("finished_run"), run, symlinks=True)
        mutate(run, case["run"]["path"], case["run"]["content"], corpus / "outside")
    if case.get("make") == "long_csv":
        argv = [str(request.getfixturevalue("long_csv")) if a == "LONG_CSV" else a for a in argv]
    if case.get("make") == "big_spec":  # 1 MB and 10 MB of formula: refused at once, not parsed for minutes
        for mb in (1, 10):
            big = corpus / f"big_{mb}MB.stl"
            big.write_text("task = " + " and ".join(["x >= 0"] * (mb * 1_000_000 // 11)) + "\n")
            argv = [big.name if a == f"BIG_SPEC_{mb}MB" else a for a in argv]
    argv = [a.replace("RUNS/", str(corpus / "new_runs") + "/") for a in argv]
    t = time.perf_counter()
    code, out = invoke(argv, bool(case.get("subprocess")))
    took = time.perf_counter() - t
    if run is not None:
        release(run)
    check_result(code, out, needles, case["exit"], took)
    for absent in case.get("absent", []):
        assert absent not in out, f"{absent!r} in:\n{out}"
    if (corpus / "outside").exists():
        assert not [p for p in (corpus / "outside").rglob("*") if p.is_file()], "wrote outside the run directory"
