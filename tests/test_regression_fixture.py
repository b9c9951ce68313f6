"""Bit-for-bit regression of the whole loop against numbers recorded before issue 9's restructuring.

``tests/fixtures/regression_unicycle.json`` was written by running this module as a script
(``python tests/test_regression_fixture.py``) on the code as it stood before the loop was split
(commit d9d22ea): ``stlctl train`` on the unicycle reach-avoid task with small settings and a
fixed seed, two cycles. The test runs the same command on the current code and asserts that every
evaluation number, every model/policy training statistic, the data collected, the calibration and
the final weights are identical. Only wall-clock measurements (milliseconds, seconds) are left out.

It goes through the command line on purpose: that interface is what the restructuring keeps.

Bit for bit holds on the CPU kind the fixture was recorded on (``recorded_on``: an Intel Xeon, with
AVX-512 kernels in MKL; the field was added later, naming the machine every benchmark of that
time reports). Another CPU's float kernels (an AMD EPYC with AVX2) round differently, so there the
numbers are compared to a relative 1e-3 (measured: at most 1.8e-4, most below 3e-6), every count and
name exactly, and the checksums of weights and data are not compared. Either way the single-step
commands must reproduce ``stlctl train`` on this machine bit for bit.
"""

from __future__ import annotations

import hashlib
import json
import math
import platform
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

import stlctl

FIXTURE = Path(__file__).resolve().parent / "fixtures" / "regression_unicycle.json"
SETTINGS = {"n_init_runs": 12, "runs_per_cycle": 4, "eval_episodes": 8, "eval_workers": 1,
            "explore.amplitude": 0.6, "explore.correlation": 0.5, "explore.target_survival": 0.5,
            "model.hidden": "[32, 32]", "model.max_epochs": 30, "policy.layers": 1, "policy.width": 16,
            "improve.n_rollouts": 16, "improve.max_iterations": 30, "improve.min_iterations": 2,
            "improve.val_size": 16, "improve.val_every": 4,
            # the paper's single model in the filter: the behaviour the fixture pinned (cbf.ensemble
            # came later; tests/test_filter_ensemble.py covers it)
            "cbf.ensemble": 1}
SEED, CYCLES = 5, 2
TIMING = ("_ms", "seconds", "time", "ms_")  # wall-clock numbers: never reproducible


def _is_timing(key: str) -> bool:
    return any(t in key for t in TIMING)


def _numbers(d: Any) -> Any:
    """``d`` without its wall-clock entries (recursively)."""
    if isinstance(d, dict):
        return {k: _numbers(v) for k, v in d.items() if not _is_timing(k)}
    if isinstance(d, list):
        return [_numbers(v) for v in d]
    return d


def weights_sha256(path: Path) -> str:
    """Checksum of a checkpoint's tensors (names, dtypes, shapes and raw bytes, sorted by name)."""
    state = torch.load(path, weights_only=True)["state_dict"]
    h = hashlib.sha256()
    for name in sorted(state):
        t = state[name].detach().cpu().contiguous()
        h.update(f"{name}:{t.dtype}:{tuple(t.shape)}".encode())
        h.update(t.numpy().tobytes() if t.dtype != torch.bfloat16 else t.float().numpy().tobytes())
    return h.hexdigest()


def data_sha256(run: Path) -> str:
    h = hashlib.sha256()
    for p in sorted((run / "data").glob("run-*.npz")):
        with np.load(p) as z:
            h.update(np.ascontiguousarray(z["states"]).tobytes())
            h.update(np.ascontiguousarray(z["controls"]).tobytes())
            meta = {k: v for k, v in json.loads(str(z["meta"])).items() if not _is_timing(k)}
            h.update(json.dumps(meta, sort_keys=True).encode())
    return h.hexdigest()


SPEC = Path(stlctl.__file__).resolve().parent / "resources" / "specs" / "reach_avoid.stl"
SETS = [a for k, v in SETTINGS.items() for a in ("--set", f"{k}={v}")]


def measure(run: Path) -> dict[str, Any]:
    """Train the fixture's run in ``run`` through the CLI and collect every reproducible number."""
    from stlctl.cli import app

    r = CliRunner().invoke(app, ["train", str(SPEC), "--robot", "unicycle", "--run", str(run),
                                 "--seed", str(SEED), "--cycles", str(CYCLES), *SETS])
    assert r.exit_code == 0, r.output
    return numbers(run)


def numbers(run: Path) -> dict[str, Any]:
    """Every reproducible number of a finished run directory."""
    out: dict[str, Any] = {"eval": {}, "weights": {}, "metrics": [], "calibration": {}}
    for k in range(1, CYCLES + 1):
        d = run / "cycles" / f"{k:03d}"
        out["eval"][str(k)] = _numbers(json.loads((d / "eval.json").read_text()))
        out["weights"][str(k)] = {"model": weights_sha256(d / "model.pt"), "policy": weights_sha256(d / "policy.pt")}
        if (d / "calibration.json").exists():
            out["calibration"][str(k)] = json.loads((d / "calibration.json").read_text())
    for line in (run / "metrics.jsonl").read_text().splitlines():
        rec = json.loads(line)
        # step timings vary; the learning curves (issue 11) are newer than the fixture and follow from
        # the weights, which are compared by hash
        if rec["event"] not in ("step", "model_curve", "policy_curve"):
            out["metrics"].append(_numbers(rec))
    out["data"] = data_sha256(run)
    out["data_files"] = len(list((run / "data").glob("run-*.npz")))
    return out


def cpu() -> dict[str, str]:
    """The float-kernel identity of this machine: CPU model and torch build."""
    name = platform.processor()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                name = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": name, "torch": torch.__version__}


def check(got: dict[str, Any]) -> None:
    want = json.loads(FIXTURE.read_text())
    got = json.loads(json.dumps(got))  # the same JSON round trip as the record
    # metrics.jsonl in order per event kind: a background evaluation (eval_overlap) logs cycle k's
    # eval line after cycle k + 1's model and policy lines; every number is still compared
    got["metrics"], want["metrics"] = by_event(got["metrics"]), by_event(want["metrics"])
    if want.get("recorded_on") != cpu():
        for key in ("eval", "calibration", "metrics", "data_files"):
            assert_close(got[key], want[key], key)
        return
    assert got["weights"] == want["weights"]
    assert got["data"] == want["data"] and got["data_files"] == want["data_files"]
    assert got["eval"] == want["eval"]
    assert got["calibration"] == want["calibration"]
    assert got["metrics"] == want["metrics"]


def by_event(lines: list[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(lines, key=lambda rec: rec["event"])  # stable: each event kind keeps its order


def assert_close(got: Any, want: Any, where: str) -> None:
    """Equal structure, names and counts; floats to a relative 1e-3 (another CPU's rounding)."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), where
        for k in want:
            assert_close(got[k], want[k], f"{where}/{k}")
    elif isinstance(want, list):
        assert isinstance(got, list) and len(got) == len(want), where
        for i, (g, w) in enumerate(zip(got, want, strict=True)):
            assert_close(g, w, f"{where}[{i}]")
    elif isinstance(want, float) and isinstance(got, (int, float)) and not isinstance(got, bool):
        assert math.isclose(got, want, rel_tol=1e-3, abs_tol=1e-6), f"{where}: {got} != {want}"
    else:
        assert got == want, f"{where}: {got!r} != {want!r}"


@pytest.fixture(scope="module")
def loop_run(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Any]:
    return measure(tmp_path_factory.mktemp("loop") / "run")


def test_loop_reproduces_the_recorded_fixture_bit_for_bit(loop_run: dict[str, Any]) -> None:
    check(loop_run)


def test_the_single_step_commands_reproduce_it_too(tmp_path: Path, loop_run: dict[str, Any]) -> None:
    """The same run, one command per step (the one scheduler decides which step comes next):
    identical to ``stlctl train`` here, bit for bit on every CPU."""
    from stlctl.cli import app

    run = str(tmp_path / "run")
    commands = [["collect", str(SPEC), "--robot", "unicycle", "--run", run, "--seed", str(SEED),
                 "--set", f"cycles={CYCLES}", *SETS],
                ["train-model", run], ["train-policy", run], ["collect", str(SPEC), "--run", run], ["eval", run],
                ["train-model", run], ["train-policy", run], ["eval", run]]
    for args in commands:
        r = CliRunner().invoke(app, args)
        assert r.exit_code == 0, (args, r.output)
    got = json.loads(json.dumps(numbers(tmp_path / "run")))
    want = json.loads(json.dumps(loop_run))
    got["metrics"], want["metrics"] = by_event(got["metrics"]), by_event(want["metrics"])
    assert got == want


if __name__ == "__main__":  # record the fixture (only on the code the fixture is meant to pin)
    import tempfile

    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        doc = measure(Path(tmp) / "run")
    doc["recorded_on"] = cpu()
    doc["recorded_with"] = {"stlctl": str(Path(stlctl.__file__).parent), "argv": sys.argv,
                            "settings": SETTINGS, "seed": SEED, "cycles": CYCLES}
    FIXTURE.parent.mkdir(exist_ok=True)
    FIXTURE.write_text(json.dumps(doc, indent=1, sort_keys=True) + "\n")
    print(f"wrote {FIXTURE}")
