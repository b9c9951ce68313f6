# ruff: noqa: F821 - a template: the *Steps base classes are pasted in at @@STEPS@@ by the writer
"""A stlctl controller exported by ``stlctl export``: the LSTM policy, the learned model and the CBF
safety filter, in numpy + clarabel only (no torch, no pybullet, no stlctl).

    import sys; sys.path.insert(0, "DIR")
    from stlctl_controller import Controller
    ctrl = Controller.load("DIR")
    ctrl.reset()
    u = ctrl.act(x)                  # policy, then the safety filter
    u_raw = ctrl.act(x, filter=False)
    ctrl.last_info                   # u_nom, u, t, and the filter's info (active rows, margins, ...)

Files next to this one: controller.npz (weights and the filter's problem data), controller.json
(sizes, names, settings, provenance), _qp.py and _polish.py (the filter's convex program) and
_fk.py (an arm's forward kinematics), copied verbatim from stlctl. The step methods below are
stlctl's own numpy code, copied by the exporter (FastPolicy, NumpyModel, CBFFilter.certify);
they give the same controls as the package.
"""

from __future__ import annotations

import importlib.util
import json
import logging
import sys
import time
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np

HERE = Path(__file__).resolve().parent
log = logging.getLogger("stlctl_controller")
TIMES = ("dynamics_ms", "jacobian_ms", "covariance_ms", "assemble_ms", "solve_ms", "polish_ms")


def _sibling(name: str) -> Any:
    """Import ``HERE/name.py`` under a private name (no sys.path change)."""
    key = f"_stlctl_export_{name.strip('_')}"
    if key in sys.modules:
        return sys.modules[key]
    spec = importlib.util.spec_from_file_location(key, HERE / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[key] = mod
    spec.loader.exec_module(mod)
    return mod


def as_numpy(a: object) -> np.ndarray:
    return np.asarray(a, dtype=np.float64)


class LinearSignals:
    """The barrier signals ``s = S x + s0`` (affine in the state, checked when exported); ``J = S``."""

    def __init__(self, S: np.ndarray, s0: np.ndarray) -> None:
        self.S, self.s0 = S, s0

    def values(self, x: np.ndarray) -> np.ndarray:
        return self.S @ x + self.s0

    def __call__(self, x_now: np.ndarray, x_next: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return self.values(x_now), self.values(x_next), self.S


class MapSignals:
    """Barrier signals of a robot whose signals are not all affine (an arm's link positions): per
    signal an affine map or a URDF chain (stlctl's ``link_position``), ``J`` by central differences
    in the package's scheme (step ``step * max(1, |x_i|)``, only the state components they read)."""

    def __init__(self, z: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        self.groups = []
        for g, kind in enumerate(meta["groups"]):
            pre = f"filter.sig.{g}."
            self.groups.append((kind, {k[len(pre):]: v for k, v in z.items() if k.startswith(pre)}))
        self.vars = [tuple(v) for v in meta["vars"]]      # (group, component) per stacked signal
        self.step, self.cols = float(meta["step"]), np.asarray(meta["cols"], dtype=np.int64)

    def h(self, X: np.ndarray) -> np.ndarray:
        outs = [g["S"] @ X.T + g["s0"][:, None] if kind == "affine" else _sibling("_fk").chain(g, X).T
                for kind, g in self.groups]
        return np.stack([outs[g][k] for g, k in self.vars], axis=-1)

    def values(self, x: np.ndarray) -> np.ndarray:
        return self.h(np.asarray(x, dtype=np.float64)[None])[0]

    def __call__(self, x_now: np.ndarray, x_next: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        c, n = len(self.cols), x_next.shape[0]
        hv = self.step * np.maximum(1.0, np.abs(x_next[self.cols]))
        eye = np.eye(n)[self.cols]
        X = np.vstack([x_next, x_now, x_next + eye * hv[:, None], x_next - eye * hv[:, None]])
        H = self.h(X)
        J = np.zeros((H.shape[1], n))
        J[:, self.cols] = (H[2:c + 2] - H[c + 2:]).T / (2.0 * hv)
        return H[1], H[0], J


class Rows:
    """Barrier rows ``b_j(s) = s'Q_j s + q_j's + c_j``."""

    def __init__(self, Q: np.ndarray, q: np.ndarray, c: np.ndarray) -> None:
        self.Q, self.q, self.c = Q, q, c

    def at(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        Qs = self.Q @ s
        return Qs @ s + self.q @ s + self.c, Qs


_qp = _sibling("_qp")
QPResult, make_qp, polish = _qp.QPResult, _qp.make_qp, _sibling("_polish").polish

# @@STEPS@@


class Policy(_PolicySteps):
    def __init__(self, z: dict[str, np.ndarray], meta: dict[str, Any]) -> None:
        p = meta["policy"]
        self.n, self.m, self.layers, self.H = p["n"], p["m"], p["layers"], p["H"]
        H, dtype = self.H, np.dtype(p["dtype"])
        self.W = [z[f"policy.W.{k}"] for k in range(self.layers)]
        self.head, self.u_half, self.u_mid = z["policy.head"], z["policy.u_half"], z["policy.u_mid"]
        self.v = [np.zeros(W.shape[1], dtype=dtype) for W in self.W]
        for v in self.v:
            v[-1] = 1.0
        self.c = [np.zeros(H, dtype=dtype) for _ in range(self.layers)]
        self.gates, self.tmp, self.u = np.zeros(4 * H, dtype=dtype), np.zeros(H, dtype=dtype), np.zeros(self.m, dtype)
        self._h = [v[v.shape[0] - H - 1: v.shape[0] - 1] for v in self.v]
        self._hz = self.v[-1][self.v[-1].shape[0] - H - 1:]


class Model(_ModelSteps):
    def __init__(self, z: dict[str, np.ndarray], p: dict[str, Any], pre: str = "model.") -> None:
        self.n, self.m, self.n_z, self.keep, self.width = p["n"], p["m"], p["n_z"], p["keep"], p["width"]
        for net in ("f", "g"):
            hidden = [(z[f"{pre}{net}.W.{i}"], z[f"{pre}{net}.b.{i}"]) for i in range(p[f"{net}_layers"])]
            setattr(self, f"{net}_hidden", hidden)
            setattr(self, f"{net}_out", (z[f"{pre}{net}.Wo"], z[f"{pre}{net}.bo"]))
        for k in ("x_mean", "x_std", "d_mean", "d_std", "u_scale", "cuts", "pairs"):
            setattr(self, k, z[f"{pre}{k}"])
        self.rng = np.random.default_rng(0)
        self._x = None


class Ensemble(_EnsembleSteps):
    """The mean of several models (a run's first cycles: ``cbf.ensemble``)."""

    def __init__(self, members: list[Model]) -> None:
        self.members, self.n, self.m, self.n_z = members, members[0].n, members[0].m, members[0].n_z


def _model(z: dict[str, np.ndarray], meta: dict[str, Any]) -> Model | Ensemble:
    p = meta["model"]
    if "ensemble" in p:
        return Ensemble([Model(z, q, f"model.{i}.") for i, q in enumerate(p["ensemble"])])
    return Model(z, p)


class Filter(_FilterSteps):
    def __init__(self, z: dict[str, np.ndarray], meta: dict[str, Any], model: Model | Ensemble) -> None:
        f = meta["filter"]
        settings = dict(f["clarabel"])
        self.cfg = SimpleNamespace(**{**f["cfg"], "backend": "clarabel"}, clarabel_settings=lambda: dict(settings))
        self.n, self.m, self.R = meta["n_state"], meta["n_control"], f["R"]
        self.u_low, self.u_high = z["filter.u_low"], z["filter.u_high"]
        self.u_scale = float(max(1.0, np.max(self.u_high - self.u_low)))
        for k in ("a_win", "b_win", "lam_rows", "q", "c", "is_soc", "Lt", "soc_of_row", "w"):
            setattr(self, k, z[f"filter.{k}"])
        self.rows = Rows(z["filter.Q"], self.q, self.c)
        self.lin = LinearSignals(z["filter.S"], z["filter.s0"]) if "filter.S" in z else MapSignals(z, f["signal_maps"])
        self.dynamics, self.covariance = model.dynamics, model.covariance
        self.n_infeasible = 0
        self.qp = make_qp("clarabel", self.w, self.cfg.slack_penalty, f["soc_dims"], settings)
        self.soc_dims = tuple(k for k in f["soc_dims"] if k > 0)
        self._pruned: dict[int, Any] = {}


class Controller:
    """``reset()``, ``act(x) -> u`` (policy then filter), ``act(x, filter=False)``, ``last_info``."""

    def __init__(self, directory: str | Path = HERE) -> None:
        directory = Path(directory)
        self.meta = json.loads((directory / "controller.json").read_text())
        with np.load(directory / "controller.npz") as data:
            z = {k: data[k] for k in data.files}
        self.n_state, self.n_control = self.meta["n_state"], self.meta["n_control"]
        self.policy = Policy(z, self.meta)
        self.filter = Filter(z, self.meta, _model(z, self.meta)) if self.meta.get("filter") else None
        self.t, self.last_info = 0, {}

    @classmethod
    def load(cls, directory: str | Path = HERE) -> Controller:
        return cls(directory)

    def reset(self, seed: int = 0) -> None:
        """Start a new run: zero the policy's memory, ``t = 0``, restart the filter's random masks."""
        if not isinstance(seed, int | np.integer) or isinstance(seed, bool) or seed < 0:  # 1.5 was taken as 1
            raise ValueError(f"reset: seed must be an int >= 0, got {seed!r:.60}")
        self.policy.reset()
        self.t, self.last_info = 0, {}
        if self.filter is not None:
            self.filter.reseed(seed)

    def act(self, x: Any, filter: bool = True) -> np.ndarray:  # noqa: A002
        """The control for state ``x (n,)`` at the current step; then ``t`` advances.

        ``last_info``: ``t``, ``u_nom``, ``u``, ``policy_ms``, ``filtered``, ``modified`` and, when the
        filter ran, ``filter`` (its diagnostics and ``correction = |u - u_nom|``), as in stlctl.
        """
        if not isinstance(filter, bool | np.bool_):  # filter=None must not mean "no safety filter"
            raise TypeError(f"act: filter must be True or False, got {filter!r:.60}")
        if hasattr(x, "detach"):  # a torch tensor, perhaps one that requires grad: its values, as stlctl takes them
            x = x.detach().cpu().numpy()
        try:  # None would become [nan], a text numpy's own words: say what a state is, as stlctl does
            x = np.asarray(x if x is not None else "", dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise ValueError(f"act: expected a state of {self.n_state} numbers, got {x!r:.80}") from None
        if x.shape != (self.n_state,) or not np.isfinite(x).all():
            raise ValueError(f"act: expected a finite state of {self.n_state} numbers, got {x.tolist()}")
        t0 = time.perf_counter()
        u_nom = self.policy(x)
        info: dict[str, Any] = {"t": self.t, "u_nom": u_nom, "policy_ms": (time.perf_counter() - t0) * 1e3,
                                "filtered": False, "modified": False}
        u = u_nom
        if filter and self.filter is not None:
            u, finfo = self.filter.certify(x, u_nom, self.t)
            info["filter"] = {**finfo, "correction": float(np.linalg.norm(u - u_nom))}
            info["filtered"], info["modified"] = True, bool(finfo["modified"])
        info["u"] = u
        self.last_info = info
        self.t += 1
        return u
