"""Run directories: one self-describing folder per training run, safe against interruption.

Layout (``runs/<date>-<time>_<spec>_<robot>_s<seed>/``)::

    config.yaml      every resolved setting, versions, git commit, the command line
    spec.stl         copy of the spec;  robot.yaml  copy of the descriptor
    state.json       the steps finished so far (what ``--resume`` continues from)
    data/            one ``run-NNNNN.npz`` per system run, written once, never rewritten
    cycles/NNN/      model.pt, policy.pt, eval.json, ... per cycle (:class:`CycleDir` names them)
    metrics.jsonl    one JSON object per event, appended
    report.md        the per-cycle table
    plots/           PNG figures

Every file is written to a temporary name in the same folder and renamed into place, so a kill
at any moment leaves either the old file or the new one, never half of one. Reading creates
nothing: folders appear when the first file is written into them.
"""

from __future__ import annotations

import json
import os
import platform
import shutil
import subprocess
import sys
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from datetime import datetime
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from stlctl.atomic import atomic_write_bytes, atomic_write_text, json_plain
from stlctl.errors import UserError

FORMAT_VERSION = 1
RUNS_DIR = Path("runs")


class RunDirError(UserError):
    """A run directory is missing, incomplete, from another version, or not writable."""


def versions() -> dict[str, str]:
    import importlib.metadata as md

    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("stlctl", "torch", "numpy", "pybullet", "cvxpy", "clarabel", "lark"):
        try:
            out[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            out[pkg] = "not installed"
    return out


def git_commit() -> str:
    try:
        here = Path(__file__).resolve().parent
        res = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=5)
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=5)
        if res.returncode == 0:
            return res.stdout.strip() + ("-dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return "unknown"


EVAL_KEYS = {"success_rate", "unsafe_rate", "mean_robustness", "episodes", "estops"}  # per mode in eval.json


def read_json(path: Path, fix: str) -> Any:
    """A run directory's JSON file; a damaged one is a RunDirError naming it and how to ``fix`` it."""
    try:
        return json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise RunDirError(f"{path} is damaged ({type(exc).__name__}: {exc}); {fix}") from None


def default_run_name(spec_name: str, robot_name: str, seed: int) -> str:
    """``<date>-<time>_<spec>_<robot>_s<seed>``: one path component whatever the names hold."""
    from stlctl.runlock import safe_name

    return f"{datetime.now():%Y%m%d-%H%M%S}_{safe_name(spec_name)}_{safe_name(robot_name)}_s{int(seed)}"


@dataclass(frozen=True)
class CycleDir:
    """``cycles/NNN/``: the files of one cycle. Paths only; nothing is created by naming them."""

    path: Path
    k: int

    model = property(lambda self: self.path / "model.pt", doc="the dynamics model's checkpoint")
    policy = property(lambda self: self.path / "policy.pt", doc="the policy's checkpoint")
    eval_json = property(lambda self: self.path / "eval.json", doc="the loop's evaluation of the cycle")
    calibration = property(lambda self: self.path / "calibration.json", doc="the filter's per-row lambdas")
    policy_curve = property(lambda self: self.path / "policy_curve.json", doc="policy improvement's curves")

    @property
    def trained(self) -> bool:
        """Both the model and the policy of this cycle exist (it can be evaluated or deployed)."""
        return self.model.exists() and self.policy.exists()

    def read_eval(self) -> dict[str, Any] | None:
        """The cycle's recorded evaluation (``eval.json``), or None before its eval step."""
        if not self.eval_json.exists():
            return None
        d = read_json(self.eval_json, again := f"restore it or remove it (stlctl eval RUN --cycle {self.k} reruns it)")
        ok = isinstance(d, dict) and isinstance(d.get("cycle"), int) and all(
            isinstance(d[m], dict) and d[m].keys() >= EVAL_KEYS for m in ("cbf", "no_cbf") if m in d)
        if not ok:
            raise RunDirError(f"{self.eval_json} is damaged (not a cycle's evaluation: {json.dumps(d)[:60]}); {again}")
        return d


@dataclass
class RunDir:
    path: Path

    # ------------------------------------------------------------ creation / opening
    @classmethod
    def create(cls, path: Path, config: dict[str, Any], spec_path: Path, robot_path: Path,
               force: bool = False) -> RunDir:
        """A new run directory; an existing non-empty one is an error unless ``force``."""
        from stlctl.runlock import hold, release

        path = Path(path)
        if path.is_symlink():
            raise RunDirError(f"{path} is a symbolic link; give the run directory's real path")
        if path.exists() and not path.is_dir():
            raise RunDirError(f"{path} exists and is not a directory")
        if path.exists() and any(path.iterdir()):
            cfg, state = path / "config.yaml", path / "state.json"
            if not (state.is_file() or cfg.is_file() and cfg.read_bytes().startswith(b"format_version:")
                    or {q.name for q in path.iterdir()} <= {".lock", ".write-test"}):  # killed before config.yaml
                # --force replaces a run, never a folder of the user's (a `--run .` typo emptied the project)
                raise RunDirError(f"{path} is not empty and holds no stlctl run: choose a new --run")
            if not force:
                why = "" if state.is_file() else " (no state.json: its creation was interrupted, or is under way)"
                use = "" if why else f"--resume {path} to continue it or "  # --resume cannot open a half run
                raise RunDirError(f"{path} already exists{why}; use {use}--force to replace it")
            hold(path)  # never replace a run another process is writing
            shutil.rmtree(path)
            release(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            try:
                path.mkdir()  # exclusively: of two processes creating one run, the second stops here
            except FileExistsError:
                if any(path.iterdir()):
                    raise RunDirError(f"{path} was just created by another process; use --resume {path}") from None
            hold(path)
            probe = path / ".write-test"
            probe.write_bytes(b"x" * 1024)
            probe.unlink()
        except OSError as exc:
            raise RunDirError(f"cannot write to {path}: {exc.strerror or exc}") from None
        free = shutil.disk_usage(path).free
        if free < 50 * 2**20:
            raise RunDirError(f"only {free / 2**20:.0f} MiB free on the disk holding {path}; need at least 50 MiB")
        run = cls(path)
        meta = {"format_version": FORMAT_VERSION, "created": datetime.now().isoformat(timespec="seconds"),
                "command": " ".join(sys.argv), "git_commit": git_commit(), "versions": versions()}
        atomic_write_text(path / "config.yaml", yaml.safe_dump({**meta, **config}, sort_keys=False))
        atomic_write_text(path / "spec.stl", Path(spec_path).read_text())
        from stlctl.robots.urdf_descriptor import portable_descriptor_text  # a relative urdf: made absolute

        atomic_write_text(path / "robot.yaml", portable_descriptor_text(Path(robot_path)))
        from stlctl.robots.plugins import copy_user_modules  # a user's system code, next to robot.yaml

        copy_user_modules(Path(robot_path), path)
        for sub in ("data", "cycles", "plots"):
            (path / sub).mkdir(exist_ok=True)
        run.save_state({"done": []})
        return run

    @classmethod
    def open(cls, path: Path) -> RunDir:
        from stlctl.runlock import refuse_symlinks
        path = Path(path)
        if not path.is_dir():
            raise RunDirError(f"no run directory at {path}")
        for name in ("config.yaml", "spec.stl", "robot.yaml", "state.json"):  # before the walk: not the whole of /
            if not (path / name).exists():
                raise RunDirError(f"{path} is incomplete: {name} is missing (not a stlctl run directory?)")
        refuse_symlinks(path)  # a planted link would make a resumed run write wherever it points
        return cls(path).of_this_format()

    def of_this_format(self) -> RunDir:
        """``self``, if its ``config.yaml`` names the run-directory format this stlctl reads."""
        if (version := self.config().get("format_version")) == FORMAT_VERSION:
            return self
        raise RunDirError(f"{self.path} was written by run-directory format {version}; this stlctl reads format "
                          f"{FORMAT_VERSION}")

    # ------------------------------------------------------------ metadata
    def config(self) -> dict[str, Any]:
        try:
            doc = yaml.safe_load((self.path / "config.yaml").read_text()) or {}
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as exc:
            raise RunDirError(f"{self.path}/config.yaml is not valid YAML: {exc}") from None
        if not isinstance(doc, dict):
            raise RunDirError(f"{self.path}/config.yaml: expected a mapping at the top level, got {type(doc).__name__}")
        return doc

    def state(self) -> dict[str, Any]:
        st = read_json(self.path / "state.json", "restore it from a copy")
        done = st.get("done") if isinstance(st, dict) else None
        if not isinstance(done, list) or not all(isinstance(x, str) and x.partition(":")[2].isdigit() for x in done):
            raise RunDirError(f"{self.path}/state.json: expected an object with a list 'done' of finished steps "
                              f"(\"model:2\"), got {json.dumps(st)[:60]}")
        return st

    def save_state(self, state: dict[str, Any]) -> None:
        atomic_write_text(self.path / "state.json", json.dumps(state, indent=2))

    def is_done(self, step: str) -> bool:
        return step in self.state()["done"]

    def mark_done(self, step: str, **extra: Any) -> None:
        st = self.state()
        if step not in st["done"]:
            st["done"].append(step)
        st.update(extra)
        self.save_state(st)

    def log(self, event: str, **fields: Any) -> None:
        """Append one line to metrics.jsonl (appends of one short line are atomic enough: a torn
        last line is skipped by :meth:`metrics`)."""
        rec = {"event": event, "time": datetime.now().isoformat(timespec="seconds"), **fields}
        with open(self.path / "metrics.jsonl", "a") as fh:
            # non-finite numbers as null: every line is strict JSON
            fh.write(json.dumps(json_plain(rec), default=str, allow_nan=False) + "\n")
            fh.flush()
            os.fsync(fh.fileno())

    def metrics(self) -> list[dict[str, Any]]:
        """The records of metrics.jsonl; a torn or damaged line (not a JSON object, not UTF-8, a step
        without its name and seconds) is skipped: the file is a log, never a reason to fail."""
        p = self.path / "metrics.jsonl"
        out = []
        for line in (p.read_bytes().decode("utf-8", "replace") if p.exists() else "").splitlines():
            try:
                rec = json.loads(line)
            except json.JSONDecodeError:
                continue
            if isinstance(rec, dict) and (rec.get("event") != "step" or isinstance(rec.get("step"), str)
                                          and isinstance(rec.get("seconds"), int | float)):
                out.append(rec)
        return out

    # ------------------------------------------------------------ data
    def data_files(self) -> list[Path]:
        return sorted((self.path / "data").glob("run-*.npz"))

    def append_run(self, states: np.ndarray, controls: np.ndarray, **meta: Any) -> Path:
        """Save one system run (states (L+1, n), controls (L, m)) as a new file; never overwrites."""
        index = len(self.data_files())
        path = self.path / "data" / f"run-{index:05d}.npz"
        while path.exists():
            index += 1
            path = self.path / "data" / f"run-{index:05d}.npz"
        import io

        buf = io.BytesIO()
        np.savez(buf, states=states, controls=controls, meta=json.dumps(json_plain(meta), default=str))
        atomic_write_bytes(path, buf.getvalue())
        return path

    def iter_runs(self, files: list[Path] | None = None) -> Iterator[tuple[np.ndarray, np.ndarray, dict[str, Any]]]:
        """``(states, controls, meta)`` of each system run (of ``files``, default all), in order."""
        for p in self.data_files() if files is None else files:
            try:
                with np.load(p, allow_pickle=False) as z:
                    item = z["states"], z["controls"], json.loads(str(z["meta"]))
            except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as exc:
                raise RunDirError(f"{p}: not a readable system run ({type(exc).__name__}: {exc}); remove it "
                                  "(a run interrupted while writing leaves no such file) or restore it") from None
            yield item

    # ------------------------------------------------------------ cycles, plots
    def cycle(self, k: int) -> CycleDir:
        return CycleDir(self.path / "cycles" / f"{k:03d}", k)

    def cycles(self) -> list[CycleDir]:
        """Every cycle folder present, in order."""
        return [self.cycle(int(p.name)) for p in sorted((self.path / "cycles").glob("[0-9][0-9][0-9]"))]

    def trained_cycles(self) -> list[int]:
        """Cycles with both a model and a policy."""
        return [c.k for c in self.cycles() if c.trained]

    @property
    def plots(self) -> Path:
        return self.path / "plots"
