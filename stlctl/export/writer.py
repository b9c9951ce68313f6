"""``export_controller(ctrl, out)``: write a trained controller as numpy arrays plus a small runtime.

Format (why not ONNX or TorchScript): the policy is a 3 x 64 LSTM run one step at a time, the
model two small MLPs, the filter a QP; stlctl already runs all three in numpy on the robot
(:class:`~stlctl.learn.policy.FastPolicy`, :class:`~stlctl.learn.fastmodel.NumpyModel`, the
Clarabel fast path). Their weights in one ``.npz`` and their step code in one ``.py`` need nothing
beyond numpy and clarabel; ONNX would add onnxruntime (tens of MB) for the policy alone and could
not express the filter, and TorchScript needs torch, the dependency the export exists to drop.

The step code is not a second implementation: the writer copies the package's own methods
(:data:`STEPS`) into the runtime file with :func:`inspect.getsource`, so the exported controller
cannot drift from the package; ``tests/test_export.py`` checks the controls agree to 1e-6.
"""

from __future__ import annotations

import ast
import inspect
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from stlctl.atomic import strict_json
from stlctl.errors import UserError

FORMAT = 1
RUNTIME = "stlctl_controller.py"
TEMPLATE = Path(__file__).with_name("template.py")  # read as text, never imported


class ExportError(UserError):
    """The run cannot be exported (e.g. a barrier signal the runtime cannot evaluate)."""


SKIP = {"__init__", "_check", "from_model"}  # construction (the runtime builds from arrays) and torch-only checks


def _methods(cls: type) -> list[str]:
    """Every method the class defines (plain and static), in source order, but construction: what its
    step methods may call, so that a new helper in the package travels with them."""
    return [name for name, v in vars(cls).items() if name not in SKIP
            and (inspect.isfunction(v) or isinstance(v, staticmethod))]


def _steps() -> str:
    """The ``_PolicySteps``, ``_ModelSteps``, ``_FilterSteps`` classes from the package's sources."""
    from stlctl.learn.fastmodel import EnsembleNumpyModel, NumpyModel
    from stlctl.learn.policy import FastPolicy
    from stlctl.safety import cbf

    parts = [f"MODIFIED_TOL = {cbf.MODIFIED_TOL!r}\nPRUNE_MIN_ROWS = {getattr(cbf, 'PRUNE_MIN_ROWS', 10**9)!r}\n"]
    for name, cls in (("_PolicySteps", FastPolicy), ("_ModelSteps", NumpyModel), ("_EnsembleSteps", EnsembleNumpyModel),
                      ("_FilterSteps", cbf.CBFFilter)):
        body = [inspect.getsource(getattr(cls, m)) for m in _methods(cls)]
        parts.append(f"class {name}:\n    \"\"\"Copied from {cls.__module__}.{cls.__qualname__}.\"\"\"\n\n"
                     + "\n".join(body))
    return "\n\n".join(parts)


def runtime_source() -> str:
    """The text of the runtime file: the template with the package's step methods pasted in."""
    text = TEMPLATE.read_text().split("\n", 1)[1]  # drop the template's ruff line
    return text.replace("# @@STEPS@@\n", _steps())


def _tolerance(H: np.ndarray) -> float:
    """How far from an affine fit a map's values may be and still be affine: 1e-9 (relative), or the
    rounding of a map that computes in float32 (a user's ``s[..., :2].float()`` was refused)."""
    return max(1e-9, 64 * float(np.finfo(H.dtype).eps)) * (1.0 + float(np.abs(H).max()))


def _linear_signals(filt: Any, n: int) -> tuple[np.ndarray, np.ndarray]:
    """``S, s0`` with ``h(x) = S x + s0`` for the filter's barrier signals, or an ExportError."""
    import torch

    rng = np.random.default_rng(0)
    X = rng.normal(0.0, 2.0, (64, n))
    with torch.no_grad():
        H = filt.lin.h(torch.from_numpy(X)).numpy()
    A = np.hstack([X, np.ones((len(X), 1))])
    coef, *_ = np.linalg.lstsq(A, H, rcond=None)
    err = np.abs(A @ coef - H).max()
    if err > _tolerance(H):
        names = sorted({name for name, _ in filt.lin.vars})
        raise ExportError(f"the barrier signal(s) {', '.join(names)} are not affine in the state (max error "
                          f"{err:.3g}); the standalone runtime evaluates affine signals only")
    S, s0 = coef[:n].T.copy(), coef[n].copy()
    S[np.abs(S) < 1e-12], s0[np.abs(s0) < 1e-12] = 0.0, 0.0
    return S, s0


def _affine_fit(fn: Any, n: int) -> tuple[np.ndarray, np.ndarray] | None:
    """``S, s0`` if ``fn(x) = S x + s0`` on random states (to 1e-9), else None."""
    import torch

    X = np.random.default_rng(0).normal(0.0, 2.0, (64, n))
    with torch.no_grad():
        H = fn(torch.from_numpy(X)).reshape(len(X), -1).numpy()
    A = np.hstack([X, np.ones((len(X), 1))])
    coef, *_ = np.linalg.lstsq(A, H, rcond=None)
    if np.abs(A @ coef - H).max() > _tolerance(H):
        return None
    S, s0 = coef[:n].T.copy(), coef[n].copy()
    S[np.abs(S) < 1e-12], s0[np.abs(s0) < 1e-12] = 0.0, 0.0
    return S, s0


def _chain_arrays(fn: Any, n: int) -> dict[str, np.ndarray] | None:
    """A URDF ``link_position`` signal as chain data for the runtime's numpy forward kinematics.

    The map is a closure over stlctl's :class:`~stlctl.robots.urdf.Kinematics`, the link and the
    offset; the data are read from it and the numpy result is checked against the map on random
    states (to 1e-9 m) before it is used, so a map of another form is refused, never mis-exported.
    """
    import torch

    cells = dict(zip(fn.__code__.co_freevars, [c.cell_contents for c in fn.__closure__ or ()], strict=True))
    kin, link, off = cells.get("kin"), cells.get("name"), cells.get("off")
    if not (hasattr(kin, "steps") and isinstance(link, str) and off is not None and np.shape(off) == (3,)):
        return None
    steps = kin.steps(link)
    codes = {"none": 0, "revolute": 1, "prismatic": 2}
    c = {"rot": np.stack([st.rot for st in steps]), "xyz": np.stack([st.xyz for st in steps]),
         "axis": np.stack([st.axis for st in steps]), "index": np.array([st.index for st in steps]),
         "held": np.array([st.held for st in steps], dtype=np.float64),
         "kind": np.array([codes[st.kind] for st in steps]), "off": np.asarray(off, dtype=np.float64)}
    from stlctl.export.fk import chain

    X = np.random.default_rng(1).normal(0.0, 1.5, (64, n))
    with torch.no_grad():
        want = fn(torch.from_numpy(X)).numpy()
    if np.abs(chain(c, X) - want).max() > 1e-9:
        return None
    return c


def _map_signals(filt: Any, robot: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Per barrier signal an affine map or a chain; an ExportError for anything else."""
    names = list(dict.fromkeys(name for name, _ in filt.lin.vars))
    z: dict[str, np.ndarray] = {}
    kinds = []
    for g, name in enumerate(names):
        fn = robot.signals[name].fn
        aff = _affine_fit(fn, robot.n_state)
        chain = None if aff is not None else _chain_arrays(fn, robot.n_state)
        if aff is None and chain is None:
            raise ExportError(f"barrier signal {name!r} ({robot.signals[name].source or 'a map'}) is neither affine "
                              "in the state nor a URDF link position: the standalone runtime cannot evaluate it")
        parts = {"S": aff[0], "s0": aff[1]} if aff is not None else chain
        z.update({f"filter.sig.{g}.{k}": v for k, v in parts.items()})  # type: ignore[union-attr]
        kinds.append("affine" if aff is not None else "chain")
    meta = {"groups": kinds, "vars": [[names.index(nm), int(k)] for nm, k in filt.lin.vars],
            "step": float(filt.lin.step), "cols": [int(c) for c in filt.lin.cols]}
    return z, meta


def _policy_arrays(fast: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    z = {f"policy.W.{k}": W for k, W in enumerate(fast.W)}
    z.update({"policy.head": fast.head, "policy.u_half": fast.u_half, "policy.u_mid": fast.u_mid})
    return z, {"n": fast.n, "m": fast.m, "layers": fast.layers, "H": fast.H, "dtype": str(fast.W[0].dtype)}


def _model_arrays(snap: Any, pre: str = "model.") -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    z: dict[str, np.ndarray] = {}
    meta = {"n": snap.n, "m": snap.m, "n_z": snap.n_z, "keep": snap.keep, "width": int(snap.width)}
    for net in ("f", "g"):
        hidden, (Wo, bo) = getattr(snap, f"{net}_hidden"), getattr(snap, f"{net}_out")
        for i, (W, b) in enumerate(hidden):
            z[f"{pre}{net}.W.{i}"], z[f"{pre}{net}.b.{i}"] = W, b
        z[f"{pre}{net}.Wo"], z[f"{pre}{net}.bo"] = Wo, bo
        meta[f"{net}_layers"] = len(hidden)
    for k in ("x_mean", "x_std", "d_mean", "d_std", "u_scale", "cuts", "pairs"):
        z[f"{pre}{k}"] = np.asarray(getattr(snap, k))
    return z, meta


def _filter_arrays(filt: Any, robot: Any) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    z = {f"filter.{k}": np.asarray(getattr(filt, k)) for k in
         ("u_low", "u_high", "a_win", "b_win", "lam_rows", "q", "c", "Q", "is_soc", "Lt", "soc_of_row", "w")}
    maps = None
    try:  # all barrier signals affine in the state: one matrix, exact Jacobian
        S, s0 = _linear_signals(filt, robot.n_state)
        z.update({"filter.S": S, "filter.s0": s0})
    except ExportError:
        zs, maps = _map_signals(filt, robot)
        z.update(zs)
    cfg = filt.cfg
    soc_dims = [int((filt.soc_of_row == j).sum()) for j in range(filt.R)]
    meta = {"R": filt.R, "soc_dims": soc_dims, "clarabel": cfg.clarabel_settings(),
            "cfg": {k: getattr(cfg, k) for k in ("alpha", "slack_penalty", "slack_tol", "skip_if_safe", "polish",
                                                 "backend")},
            "rows": [b.label or b.kind for b in filt.barriers], "signals": [list(v) for v in filt.lin.vars],
            "signal_maps": maps}
    return z, meta


def export_controller(ctrl: Any, out: str | Path, provenance: dict[str, Any] | None = None) -> Path:
    """Write ``ctrl`` (a :class:`stlctl.Controller`) to directory ``out``; returns ``out``."""
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise ExportError(f"{out} exists and is not a directory: choose an empty or new directory")
    if out.exists() and any(out.iterdir()) and not (out / "controller.json").exists():
        raise ExportError(f"{out} exists and is not an exported controller: choose an empty or new directory")
    robot = ctrl.robot
    z, pmeta = _policy_arrays(ctrl.policy_step)
    meta: dict[str, Any] = {"format": FORMAT, "robot": robot.name, "dt": robot.dt,
                            "state": list(robot.state_names), "controls": list(robot.control_names),
                            "u_low": list(robot.u_low), "u_high": list(robot.u_high),
                            "n_state": robot.n_state, "n_control": robot.n_control, "cycle": ctrl.cycle,
                            "spec": ctrl.spec.to_source(), "policy": pmeta, "filter": None, "model": None,
                            **(provenance or {})}
    if ctrl.filter is not None:
        snap = getattr(ctrl.filter.dynamics, "__self__", None)
        members = getattr(snap, "members", None)  # the first cycles' ensemble (stlctl.loop.ensemble)
        for one in members or [snap]:
            if one is None or not hasattr(one, "f_hidden"):
                raise ExportError("the filter's model is not the numpy snapshot (cbf.backend / fast path off?)")
        if members:
            zm, metas = {}, []
            for i, one in enumerate(members):
                zi, mi = _model_arrays(one, f"model.{i}.")
                zm.update(zi)
                metas.append(mi)
            meta["model"] = {"ensemble": metas}
        else:
            zm, meta["model"] = _model_arrays(snap)
        zf, meta["filter"] = _filter_arrays(ctrl.filter, robot)
        z.update(zm)
        z.update(zf)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except (FileExistsError, FileNotFoundError, NotADirectoryError, PermissionError) as exc:  # not a full disk
        raise ExportError(f"cannot create {out}: {exc.strerror or exc}") from None
    np.savez(out / "controller.npz", **z)
    (out / "controller.json").write_text(strict_json(meta, indent=2) + "\n")
    (out / RUNTIME).write_text(runtime_source())
    from stlctl.safety import polish, qp

    shutil.copyfile(qp.__file__, out / "_qp.py")
    shutil.copyfile(polish.__file__, out / "_polish.py")
    shutil.copyfile(Path(__file__).with_name("fk.py"), out / "_fk.py")
    (out / "README.md").write_text((ast.get_docstring(ast.parse(TEMPLATE.read_text())) or "") + "\n")
    return out

