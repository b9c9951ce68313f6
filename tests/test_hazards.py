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
