"""The filter's ensemble in the first cycles (issue 13): ``cbf.ensemble`` models on bootstrap resamples.

In cycles ``1..cbf.ensemble_cycles`` the model step fits, next to the paper's model (which policy
improvement uses, unchanged), ``K = cbf.ensemble`` more models, member ``i`` on a bootstrap
resample of the *runs* (whole runs, drawn with replacement: the transitions of one run are not
independent), from its own initialisation and seed. The cycle's filter then predicts with their
mean (:class:`stlctl.learn.fastmodel.EnsembleNumpyModel`) in the collection, its recalibration and
the evaluation.

Files: ``cycles/k/ensemble-<i>.pt`` and, written last, ``cycles/k/ensemble.json`` (the member files,
the settings and the data they saw). A cycle without ``ensemble.json`` (ensemble off, a later cycle,
a run made before this existed) uses the single model, as before.
"""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import torch

from stlctl.atomic import atomic_write_text
from stlctl.learn import checkpoint
from stlctl.learn.checkpoint import CheckpointError
from stlctl.learn.dynamics import DynamicsModel
from stlctl.learn.model import TransitionsError, train_model
from stlctl.runs import RunDirError

if TYPE_CHECKING:
    from stlctl.loop.context import RunContext
    from stlctl.loop.rundata import RunData

MANIFEST = "ensemble.json"
REDRAWS = 100  # bootstrap draws a member may make before its data is reported too small


def wanted(ctx: RunContext, k: int) -> bool:
    """Does cycle ``k``'s model step fit an ensemble for the filter?"""
    cbf = ctx.cfg.cbf
    return cbf.ensemble > 1 and k <= cbf.ensemble_cycles and bool(ctx.spec.barriers)


def fit_members(ctx: RunContext, k: int, data: RunData,
                progress: Callable[[], None] | None = None) -> list[Path]:
    """Fit and save cycle ``k``'s members, then its manifest; returns the member files."""
    cfg, cycle = ctx.cfg, ctx.run.cycle(k)
    runs = [r for r in data.runs if len(r.controls)]
    paths = []
    for i in range(cfg.cbf.ensemble):
        rng, seed = ctx.seeds.ensemble_member(k, i)
        for draw in range(REDRAWS + 1):
            trans = data.transitions([runs[j] for j in rng.integers(0, len(runs), len(runs))]).to(cfg.device)
            torch.manual_seed(seed)  # the member's initial weights
            model = ctx.new_model().to(cfg.device)
            try:
                train_model(model, trans, cfg.model, generator=torch.Generator(device=cfg.device).manual_seed(seed))
                break
            except TransitionsError:
                # A draw of a few short runs (three runs, one e-stopped at its second step, drawn three
                # times: 6 transitions) is too small for the held-out split although all the runs
                # were not (the paper's model fitted them): draw again, from the same generator.
                if draw == REDRAWS:
                    raise
        model.cpu()
        path = cycle.path / f"ensemble-{i}.pt"
        checkpoint.save(model, path, {"cycle": k, "member": i, "transitions": len(trans)})
        paths.append(path)
        if progress is not None:
            progress()
    atomic_write_text(cycle.path / MANIFEST, json.dumps({
        "members": [p.name for p in paths], "runs": len(runs), "bootstrap": "runs, with replacement",
        "note": "the cycle's safety filter predicts with the mean of these models (cbf.ensemble)"}, indent=2))
    return paths


def load_members(ctx: RunContext, k: int) -> list[DynamicsModel] | None:
    """Cycle ``k``'s members, or None when the cycle has no ensemble (its filter uses the single model)."""
    manifest = ctx.run.cycle(k).path / MANIFEST
    if not manifest.exists():
        return None
    try:
        names = json.loads(manifest.read_text(encoding="utf-8"))["members"]
        assert isinstance(names, list) and names and all(isinstance(n, str) for n in names)
    except (OSError, ValueError, KeyError, TypeError, AssertionError):
        raise RunDirError(f"{manifest}: damaged (it lists the models of the cycle's safety filter); "
                          "rerun the cycle's model step or restore it from a copy") from None
    members = []
    for name in names:
        path = manifest.parent / Path(name).name
        try:
            members.append(checkpoint.load_model(path).eval())
        except CheckpointError as exc:
            raise RunDirError(f"{manifest} lists {path.name}, which cannot be read ({exc}); rerun the cycle's "
                              "model step or restore the file") from None
    return members
