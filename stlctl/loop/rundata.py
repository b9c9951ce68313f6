"""One read of a run's data: every system run with its identity, and the views the steps need.

The steps used to walk ``data/`` once per question (how many initial runs, the transitions, the
held-out split, the last cycle's runs, ...). :class:`RunData` reads the files once; its views
(:meth:`transitions`, :meth:`held_out`, :meth:`runs`) are then pure functions of that read, in
file order, so the transitions and their held-out mask always line up.
"""

from __future__ import annotations

import json
from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from stlctl.learn.model import Transitions
from stlctl.loop.seeds import Seeds
from stlctl.runs import RunDir, RunDirError, read_json


@dataclass(frozen=True)
class DataRun:
    """One system run as stored: states ``(L+1, n)``, controls ``(L, m)`` and its metadata."""

    path: Path
    states: np.ndarray
    controls: np.ndarray
    meta: dict[str, Any]

    @property
    def phase(self) -> str:
        return str(self.meta.get("phase"))

    @property
    def cycle(self) -> int:
        return int(self.meta.get("cycle", 0))

    @property
    def index(self) -> int:
        return int(self.meta.get("index", 0))

    @property
    def estopped(self) -> bool:
        return self.meta.get("estop_step") is not None


def _checked(r: DataRun) -> DataRun:
    """``r`` if its arrays and metadata have the shapes the writer gives them, else a RunDirError naming
    the file (a file damaged or replaced outside stlctl must not end in a traceback)."""
    S, U, meta = r.states, r.controls, r.meta
    ok = (S.ndim == 2 and U.ndim == 2 and len(S) == len(U) + 1 and S.dtype.kind in "iuf" and U.dtype.kind in "iuf"
          and isinstance(meta, dict) and isinstance(meta.get("phase", ""), str)
          and all(isinstance(meta.get(k, 0), int) for k in ("cycle", "index")))
    if not ok:
        raise RunDirError(f"{r.path}: not a system run as stlctl writes it (states {S.shape} {S.dtype}, controls "
                          f"{U.shape} {U.dtype}, metadata {json.dumps(meta)[:60]}); remove or restore it")
    return r


def _all_there(run: RunDir, runs: tuple[DataRun, ...]) -> None:
    """A RunDirError when data/ holds fewer runs of a cycle than ``collection.json`` recorded once that
    cycle's collection ended: a file was removed, and training on the rest would go on unnoticed."""
    try:
        recorded = read_json(run.path / "collection.json", "") if (run.path / "collection.json").is_file() else {}
    except RunDirError:  # a damaged record is reported where it is read (stlctl.loop.collection)
        return
    have = Counter((r.phase, r.cycle) for r in runs)
    for k, rec in recorded.items() if isinstance(recorded, dict) else ():
        want = rec.get("runs") if isinstance(rec, dict) and str(k).isdigit() else None
        got = have["init" if int(k) == 0 else "collect", int(k)] if isinstance(want, int) else 0
        if isinstance(want, int) and got < want:
            raise RunDirError(f"{run.path / 'data'} holds {got} of the {want} system runs of cycle {k} that "
                              "collection.json recorded (stlctl never removes one): restore the missing files")


@dataclass(frozen=True)
class RunData:
    runs: tuple[DataRun, ...]
    where: Path

    @classmethod
    def read(cls, run: RunDir) -> RunData:
        files = run.data_files()  # iter_runs reads them in this order, and names a damaged one
        runs = tuple(_checked(DataRun(p, *item)) for p, item in zip(files, run.iter_runs(files), strict=True))
        widths = Counter((r.states.shape[1], r.controls.shape[1]) for r in runs)
        usual = widths.most_common(1)[0][0] if widths else None
        for r in runs:  # the run's own width is the one most files share: a file that differs is the damaged one
            if (r.states.shape[1], r.controls.shape[1]) != usual:
                raise RunDirError(f"{r.path}: states {r.states.shape} and controls {r.controls.shape} do not match "
                                  f"the run's other files (n, m) = {usual}; remove or restore it")
        _all_there(run, runs)
        return cls(runs, run.path)

    def of(self, phase: str, cycle: int | None = None) -> list[DataRun]:
        """Runs of ``phase`` (``init`` / ``collect``), of one cycle if given, in file order."""
        return [r for r in self.runs if r.phase == phase and (cycle is None or r.cycle == cycle)]

    @property
    def n_transitions(self) -> int:
        return int(sum(len(r.controls) for r in self.runs))

    def transitions(self, runs: list | None = None) -> Transitions:
        """Every transition ``(x_t, u_t, x_{t+1})`` of every run (or of ``runs``, in that order,
        repeats included), as float32 tensors."""
        given = self.runs if runs is None else runs
        runs = [r for r in given if len(r.controls)]
        if not runs and given:  # collected, but each run's emergency stop fired at its first state
            raise RunDirError(f"every one of the {len(given)} system runs in {self.where} stopped at t = 0: a safety "
                              "conjunct is already violated at the start (stlctl check SPEC --robot R says from "
                              "how many initial states); narrow the robot's init or the spec's safety, or "
                              "--set emergency_stop=false")
        if not runs:
            raise RunDirError(f"{self.where} holds no transitions yet; run the initial collection first")
        for r in runs:
            if not (np.isfinite(r.states).all() and np.isfinite(r.controls).all()):
                raise RunDirError(f"{r.path} holds NaN or inf values; remove the file (or the run) and resume")
        f = torch.float32
        return Transitions(torch.as_tensor(np.concatenate([r.states[:-1] for r in runs]), dtype=f),
                           torch.as_tensor(np.concatenate([r.controls for r in runs]), dtype=f),
                           torch.as_tensor(np.concatenate([r.states[1:] for r in runs]), dtype=f))

    def held_out(self, seeds: Seeds, fraction: float) -> torch.Tensor:
        """Held-out transitions for the model's early stopping, in :meth:`transitions` order.

        Each transition's side is drawn from its run's identity (phase, cycle, index) and the seed
        alone, so a transition never moves from the held-out side to the training side (or back)
        as the data grows: a warm-started model is never validated on points it was fitted to."""
        parts = [seeds.held_out(r.phase, r.cycle, r.index).random(len(r.controls)) < fraction
                 for r in self.runs if len(r.controls)]
        return torch.as_tensor(np.concatenate(parts)) if parts else torch.zeros(0, dtype=torch.bool)
