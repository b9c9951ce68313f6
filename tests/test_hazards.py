"""Data hazards of issue 12: one writer per run directory, evaluation workers that die with their
parent, nothing written outside the run directory, and a full disk."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PY = sys.executable


def _children(pid: int) -> list[int]:
    out = []
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                fields = (d / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid:
                out.append(int(d.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state not in ("Z", "X")


WORKERS_SCRIPT = textwrap.dedent("""
    import sys, time
    import numpy as np
    from stlctl.loop.controller import SafeController
    from stlctl.loop.episode import Exploration
    from stlctl.loop.parallel import EvalJob, run_episodes
    from stlctl.robots.descriptor import load_robot
    from stlctl.spec import load_spec

    robot = load_robot("unicycle")
    spec = load_spec(sys.argv[1], robot)

    class Slow:  # a real controller, slowed so the evaluation is still running when the parent is killed
        def __init__(self):
            self.inner = SafeController(Exploration(robot, np.random.default_rng(0)))
            self.last_info = {}
        def reset(self):
            self.inner.reset()
        def act(self, x):
            time.sleep(0.02)
            u = self.inner.act(x)
            self.last_info = self.inner.last_info
            return u

    system = robot.make_system()
    x0s = [system.sample_initial_state(np.random.default_rng(i)) for i in range(40)]
    system.close()
    job = EvalJob(spec, robot, lambda mode: Slow(), ["nominal"], x0s, 0, False)
    print("start", flush=True)
    run_episodes(job, workers=2, progress=lambda n: print("episode", flush=True))
""")


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM])
def test_evaluation_workers_exit_when_the_parent_is_killed(tmp_path: Path, sig: int) -> None:
    script = tmp_path / "evaluate.py"
    script.write_text(WORKERS_SCRIPT)
    proc = subprocess.Popen([PY, str(script), str(ROOT / "specs" / "reach_avoid.stl")], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True, env={**os.environ, "OMP_NUM_THREADS": "1"})
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "start", proc.stderr.read() if proc.stderr else ""
        workers: list[int] = []
        deadline = time.time() + 60
        while len(workers) < 2 and time.time() < deadline:
            workers = _children(proc.pid)
            time.sleep(0.2)
        assert len(workers) == 2, "the evaluation did not fork two workers"
        time.sleep(1.0)
        assert proc.poll() is None and all(_alive(w) for w in workers)
        proc.send_signal(sig)
        proc.wait(timeout=30)
        deadline = time.time() + 10
        while any(_alive(w) for w in workers) and time.time() < deadline:
            time.sleep(0.2)
        left = [w for w in workers if _alive(w)]
        assert not left, f"workers {left} outlived their parent by 10 s"
    finally:
        if proc.poll() is None:
            proc.kill()
        for w in _children(proc.pid):
            os.kill(w, signal.SIGKILL)


# ---------------------------------------------------------------- run directories
SPEC = ROOT / "specs" / "reach_avoid.stl"
TINY = ["--seed", "1", *[x for kv in ("n_init_runs=3", "runs_per_cycle=2", "eval_episodes=2", "eval_workers=1",
                                      "model.hidden=[16]", "model.max_epochs=3", "policy.layers=1", "policy.width=8",
                                      "improve.n_rollouts=4", "improve.max_iterations=2", "improve.min_iterations=1",
                                      "improve.val_size=4", "improve.val_every=1") for x in ("--set", kv)]]


def cli(*args: str):  # noqa: ANN201 - a typer Result
    from typer.testing import CliRunner

    from stlctl.cli import app

    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A finished one-cycle run with tiny settings (about 10 s)."""
    run = tmp_path_factory.mktemp("runs") / "tiny"
    r = cli("train", SPEC, "--robot", "unicycle", "--run", run, "--cycles", "1", *TINY)
    assert r.exit_code == 0, r.output
    return run


@pytest.fixture
def run_copy(finished_run: Path, tmp_path: Path) -> Path:
    import shutil

    dst = tmp_path / "run"
    shutil.copytree(finished_run, dst, symlinks=True)
    return dst


def _hold_in_subprocess(run: Path) -> subprocess.Popen:
    code = (f"import time; from stlctl.runlock import hold; hold({str(run)!r}); print('held', flush=True); "
            "time.sleep(120)")
    proc = subprocess.Popen([PY, "-c", code], stdout=subprocess.PIPE, text=True)
    assert proc.stdout is not None and proc.stdout.readline().strip() == "held"
    return proc


def test_a_second_writer_is_refused_and_a_dead_writers_lock_taken_over(run_copy: Path) -> None:
    from stlctl.runlock import release

    holder = _hold_in_subprocess(run_copy)
    try:
        for args in (["train", "--resume", run_copy], ["train-model", run_copy], ["train-policy", run_copy],
                     ["collect", "--run", run_copy]):
            r = cli(*args)
            assert r.exit_code == 1, (args, r.output)
            assert f"{run_copy} is in use by pid {holder.pid}" in r.output, r.output
            assert "Traceback" not in r.output
        assert cli("report", run_copy).exit_code == 0  # readers need no lock
    finally:
        holder.kill()  # kill -9: the kernel drops the flock; the lock file (with its pid) stays
        holder.wait()
    assert (run_copy / ".lock").read_text().strip() == str(holder.pid)
    r = cli("train", "--resume", run_copy)
    assert r.exit_code == 0, r.output
    assert (run_copy / ".lock").read_text().strip() == str(os.getpid())
    release(run_copy)


def test_eval_records_its_step_only_while_no_one_else_writes(run_copy: Path) -> None:
    """``stlctl eval`` records the cycle's evaluation when it is the run's next step; while a trainer
    holds the run it evaluates and records nothing (two processes marking steps in one state.json
    would drop each other's marks), and once the run is free it records as before."""
    import json

    from stlctl.runlock import release

    state = json.loads((run_copy / "state.json").read_text())
    state["done"].remove("eval:1")  # the run's next step is cycle 1's evaluation
    (run_copy / "state.json").write_text(json.dumps(state))
    (run_copy / "cycles" / "001" / "eval.json").unlink()
    before = (run_copy / "state.json").read_text()
    holder = _hold_in_subprocess(run_copy)
    try:
        r = cli("eval", run_copy)
        assert r.exit_code == 0 and "recorded as step" not in r.output, r.output
        assert (run_copy / "state.json").read_text() == before
        assert not (run_copy / "cycles" / "001" / "eval.json").exists()
    finally:
        holder.kill()
        holder.wait()
    r = cli("eval", run_copy)
    release(run_copy)
    assert r.exit_code == 0 and "recorded as step eval:1" in r.output, r.output
    assert "eval:1" in json.loads((run_copy / "state.json").read_text())["done"]


def test_resume_of_a_finished_run_writes_nothing(run_copy: Path) -> None:
    from stlctl.runlock import release

    before = {p: p.stat().st_mtime_ns for p in run_copy.rglob("*") if p.is_file() and p.name != ".lock"}
    r = cli("train", "--resume", run_copy)
    release(run_copy)
    assert r.exit_code == 0, r.output
    after = {p: p.stat().st_mtime_ns for p in run_copy.rglob("*") if p.is_file() and p.name != ".lock"}
    assert after == before


@pytest.mark.parametrize("planted", ["metrics.jsonl", "cycles/002", "report.md"])
def test_planted_symlinks_are_refused(run_copy: Path, tmp_path: Path, planted: str) -> None:
    victim = tmp_path / "victim"
    victim.mkdir()
    (victim / "config.yaml").write_text("precious\n")
    link = run_copy / planted
    if link.is_file():
        target = victim / "config.yaml"
        link.unlink()
    else:
        target = victim
    link.symlink_to(target)
    for args in (["train", "--resume", run_copy, "--cycles", "2"], ["eval", run_copy]):
        r = cli(*args)
        assert r.exit_code == 1, r.output
        assert "symbolic link" in r.output and planted.split("/")[-1] in r.output and "Traceback" not in r.output
    assert [p.name for p in victim.iterdir()] == ["config.yaml"]
    assert (victim / "config.yaml").read_text() == "precious\n"


def test_a_folder_that_is_no_run_is_named_so_before_its_tree_is_walked(tmp_path: Path) -> None:
    """'stlctl eval /' walked the whole file system looking for symbolic links (9 s here) and then
    blamed /bin, a link, instead of saying / is no run directory (qa)."""
    folder = tmp_path / "not_a_run"
    (folder / "deep").mkdir(parents=True)
    (folder / "deep" / "lib64").symlink_to(folder)
    r = cli("eval", folder)
    assert r.exit_code == 1, r.output
    assert "config.yaml is missing (not a stlctl run directory?)" in r.output and "symbolic link" not in r.output


def test_a_traversal_name_stays_inside_runs(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import yaml

    from stlctl.robots.descriptor import load_robot

    doc = yaml.safe_load(Path(load_robot("unicycle").path).read_text())
    doc["name"] = "x/../../../victim"
    work = tmp_path / "a" / "b" / "work"
    work.mkdir(parents=True)
    (tmp_path / "victim").mkdir()
    (tmp_path / "victim" / "config.yaml").write_text("precious\n")
    evil = work / "evil.yaml"
    evil.write_text(yaml.safe_dump(doc))
    monkeypatch.chdir(work)
    r = cli("collect", SPEC, "--robot", evil, *TINY)
    made = [p for p in (work / "runs").iterdir()] if (work / "runs").exists() else []
    if r.exit_code == 0:  # the name was accepted: the run is one folder directly under runs/
        assert len(made) == 1 and made[0].parent == work / "runs" and ".." not in made[0].name
        from stlctl.runlock import release

        release(made[0])
    else:  # or the descriptor's name is refused with a message
        assert r.exit_code == 1 and "Traceback" not in r.output and "name" in r.output, r.output
    assert (tmp_path / "victim" / "config.yaml").read_text() == "precious\n"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a", "victim"]


def test_a_run_directory_one_may_not_write_is_one_line(run_copy: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """A run directory of a colleague (no write permission; as root nothing is refused, so the refusal is
    made where stlctl creates its files): one line naming the file, not a traceback (exit 70)."""
    import errno
    import tempfile

    from stlctl import atomic

    def refuse(*args: object, **kwargs: object) -> None:
        raise PermissionError(errno.EACCES, "Permission denied", str(kwargs.get("dir")))

    monkeypatch.setattr(atomic.tempfile, "mkstemp", refuse)
    r = cli("train", "--resume", run_copy, "--cycles", "2")
    monkeypatch.setattr(atomic.tempfile, "mkstemp", tempfile.mkstemp)
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert f"{run_copy}/config.yaml: Permission denied" in r.output and "fix its permissions" in r.output, r.output
    assert "cycles: 1\n" in (run_copy / "config.yaml").read_text()  # nothing changed


def test_disk_full_during_resume_is_one_line(run_copy: Path) -> None:
    """A file-size limit (RLIMIT_FSIZE: writes fail with EFBIG) while extending a finished run."""
    import resource

    def limit() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (4096, 4096))

    r = subprocess.run([str(Path(PY).parent / "stlctl"), "train", "--resume", str(run_copy), "--cycles", "2"],
                       capture_output=True, text=True, preexec_fn=limit, timeout=300,
                       env={**os.environ, "OMP_NUM_THREADS": "1"})
    out = r.stdout + r.stderr
    assert r.returncode == 1, out
    assert "Traceback" not in out and "free space" in out and f"--resume {run_copy}" in out, out
    # and with the space back, the run finishes from where it stopped
    r = cli("train", "--resume", run_copy, "--cycles", "2")
    assert r.exit_code == 0, r.output


REPORT, RESUME, EVAL, EXPORT = ["report"], ["train", "--resume"], ["eval", "--json"], ["export", "--out", "x"]
DAMAGED = [  # (file, content, the commands that read it): each says so in one line, no traceback
    ("cycles/001/eval.json", "{not json", [REPORT, RESUME]), ("cycles/001/eval.json", "{}", [REPORT, RESUME]),
    ("cycles/001/eval.json", '{"cycle": 1, "cbf": {}}', [REPORT]), ("cycles/001/eval.json", b"\x80\x81", [REPORT]),
    ("cycles/001/calibration.json", "{not json", [EVAL, EXPORT]),
    ("cycles/001/calibration.json", '{"lam_rows": [1]}', [EVAL, EXPORT]),
    ("config.yaml", b"\x80\x81", [REPORT, RESUME, EVAL]), ("config.yaml", "- a list", [REPORT, RESUME, EXPORT]),
    ("state.json", '{"done": [5]}', [REPORT, RESUME, EVAL]), ("state.json", '{"done": ["init"]}', [REPORT, EVAL]),
    ("state.json", '{"done": ["init:x", "model:1"]}', [REPORT, EVAL]),
]


@pytest.mark.parametrize(("name", "content", "commands"), DAMAGED, ids=[f"{n}={c!r:.12}" for n, c, _ in DAMAGED])
def test_damaged_run_files_are_one_line_errors(run_copy: Path, name: str, content: str | bytes,
                                               commands: list[list[str]]) -> None:
    data = content if isinstance(content, bytes) else content.encode()
    (run_copy / name).write_bytes(data)
    for cmd in commands:
        args = [cmd[0], run_copy, *[run_copy.parent / a if a == "x" else a for a in cmd[1:]]]
        if cmd is RESUME:
            args = [*cmd, run_copy]
        r = cli(*args)
        assert r.exit_code == 1 and "Traceback" not in r.output, (args, r.output)
        assert name.split("/")[-1] in r.output, (args, r.output)
    assert (run_copy / name).read_bytes() == data  # left as it was


DATA_DAMAGE = {"states_width": lambda S, U, M: (S[:, :3], U, M), "controls_length": lambda S, U, M: (S, U[:-3], M),
               "meta_not_object": lambda S, U, M: (S, U, "5"), "states_text": lambda S, U, M: (S.astype(str), U, M),
               "states_1d": lambda S, U, M: (S[:, 0], U, M)}


@pytest.mark.parametrize("gone", ["data/run-00000.npz", "data/run-00002.npz", "data"])
def test_removed_data_files_are_noticed(run_copy: Path, gone: str) -> None:
    """A system-run file (or all of data/) removed by hand: the next model would train on the rest without a
    word; collection.json recorded how many runs each cycle's collection made, so it is refused."""
    import shutil

    shutil.rmtree(run_copy / gone) if gone == "data" else (run_copy / gone).unlink()
    r = cli("train", "--resume", run_copy, "--cycles", "2")
    assert r.exit_code == 1 and "collection.json recorded" in r.output and "restore" in r.output, r.output
    assert not (run_copy / "cycles" / "002").exists()


@pytest.mark.parametrize("damage", sorted(DATA_DAMAGE))
def test_a_data_file_of_the_wrong_shape_is_named(run_copy: Path, damage: str) -> None:
    """A system-run file readable as npz but not shaped as stlctl writes it (replaced or edited by hand)
    is named in one line by the commands that read data/ (it was a numpy/torch traceback)."""
    import io

    import numpy as np

    path = run_copy / "data" / "run-00000.npz"
    with np.load(path) as z:
        S, U, M = DATA_DAMAGE[damage](z["states"], z["controls"], str(z["meta"]))
    buf = io.BytesIO()
    np.savez(buf, states=S, controls=U, meta=M)
    path.write_bytes(buf.getvalue())
    (run_copy / "collection.json").unlink()  # so that report counts the collected runs from data/
    for args in (["train", "--resume", run_copy, "--cycles", "2"], ["report", run_copy]):
        r = cli(*args)
        assert r.exit_code == 1 and "Traceback" not in r.output and "run-00000.npz" in r.output, (args, r.output)
    assert path.read_bytes() == buf.getvalue()


@pytest.mark.parametrize("junk", [b"\x80\x81\n", b"5\n[1]\n", b'{"event": "step"}\n',
                                  b'{"event": "step", "step": "model", "seconds": "x"}\n'])
def test_damaged_metrics_lines_are_skipped(run_copy: Path, junk: bytes) -> None:
    """metrics.jsonl is a log: a damaged line is skipped like a torn one, the rest still reported."""
    import json

    with open(run_copy / "metrics.jsonl", "ab") as fh:
        fh.write(junk)
    r = cli("report", run_copy)
    assert r.exit_code == 0 and "Traceback" not in r.output and "wall time: init" in r.output, r.output
    r = cli("report", run_copy, "--json")
    assert r.exit_code == 0, r.output
    assert json.loads(r.stdout)[0]["wall_seconds"]["model"] > 0


def test_a_run_whose_creation_was_interrupted_is_not_sent_to_resume(run_copy: Path) -> None:
    """Killed while its folder was being created (config.yaml written, no state.json yet): "use --resume"
    would only answer "incomplete", so the message says what happened and offers --force."""
    for name in ("state.json", "robot.yaml"):
        (run_copy / name).unlink()
    r = cli("train", SPEC, "--robot", "unicycle", "--run", run_copy, *TINY)
    assert r.exit_code == 1 and "its creation was interrupted" in r.output and "--force" in r.output, r.output
    assert "--resume" not in r.output


def test_force_never_empties_a_folder_that_holds_no_run(tmp_path: Path, run_copy: Path) -> None:
    """``--run . --force`` (or any folder of the user's) deleted everything in it before writing the run;
    a run directory is still replaced."""
    mine = tmp_path / "project"
    (mine / "src").mkdir(parents=True)
    (mine / "notes.txt").write_text("precious\n")
    (mine / "config.yaml").write_text("name: my project\n")  # a config.yaml of the user's is no run either
    for extra in ([], ["--force"]):
        r = cli("train", SPEC, "--robot", "unicycle", "--run", mine, "--cycles", "1", *TINY, *extra)
        assert r.exit_code == 1 and "holds no stlctl run" in r.output, r.output
    assert sorted(p.name for p in mine.iterdir()) == ["config.yaml", "notes.txt", "src"]
    assert (mine / "notes.txt").read_text() == "precious\n"
    (run_copy / "cycles" / "001" / "eval.json").unlink()
    r = cli("train", SPEC, "--robot", "unicycle", "--run", run_copy, "--cycles", "1", *TINY, "--force")
    assert r.exit_code == 0 and (run_copy / "cycles" / "001" / "eval.json").is_file(), r.output


def test_a_folder_of_the_run_replaced_by_a_file_is_one_line(run_copy: Path) -> None:
    """RUN/plots replaced by a file: the first plot of a resumed run was a FileExistsError traceback."""
    import shutil

    shutil.rmtree(run_copy / "plots")
    (run_copy / "plots").write_text("not a folder")
    r = cli("train", "--resume", run_copy, "--cycles", "2")
    assert r.exit_code == 1 and "Traceback" not in r.output, r.output
    assert "plots or a folder above it is a file, not a folder" in " ".join(r.output.split()), r.output


def test_a_truncated_config_is_refused_not_resumed_on_defaults(run_copy: Path) -> None:
    """config.yaml cut short before its model/policy/cbf settings: resuming on the defaults would train a
    different run (100 initial runs, 5 cycles) under the old one's name."""
    cfg = run_copy / "config.yaml"
    text = cfg.read_text()
    cfg.write_text(text[: text.index("  model:")])
    before = sorted(p.name for p in (run_copy / "data").iterdir())
    for args in (["train", "--resume", run_copy, "--cycles", "2"], ["eval", run_copy]):
        r = cli(*args)
        assert r.exit_code == 1 and "config.yaml is damaged" in r.output and "model" in r.output, r.output
    assert sorted(p.name for p in (run_copy / "data").iterdir()) == before
