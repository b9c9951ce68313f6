"""The public spec API: ``stlctl.load_spec(...) -> Spec`` and robustness of numpy or torch signals.

The engine (:mod:`stlctl.spec`) works on batch-first torch tensors ``(B, T+1, d)``; this facade
takes what a user has at hand and returns the same kind of thing:

* ``signals``: a dict ``name -> array``, or one array when the spec reads one signal (or, with a
  robot, the robot's states ``(T, n)`` / ``(B, T, n)``, mapped through its signal maps);
* each array ``(T,)`` (a scalar signal), ``(T, d)`` (one trace) or ``(B, T, d)`` (a batch), numpy
  or torch; a 2-D array is always one trace, a batch is always 3-D;
* the result: a ``float`` for one numpy trace, ``numpy (B,)`` for a numpy batch, a torch tensor
  (``()`` or ``(B,)``, gradients flowing to the input) for torch input.

>>> import numpy as np
>>> spec = load_spec("task = F[0, 3] (x >= 1)")
>>> spec.horizon
3
>>> spec.robustness(np.array([0.0, 0.5, 1.5, 0.2]))
0.5
>>> spec.satisfied({"x": np.array([0.0, 0.5, 1.0, 0.2])})   # x >= 1 holds at equality
True
>>> spec.trace(np.array([0.0, 0.5, 1.5, 0.2, 3.0]))          # rho(phi, t) for t = 0, 1
array([0.5, 2. ])
"""

from __future__ import annotations

from collections.abc import Mapping
from numbers import Integral, Real
from pathlib import Path
from typing import Any

from stlctl.api.signal_input import ArgumentTypeError, SignalShapeError, _as_tensor, _width, as_batch, flag

__all__ = ["Spec", "load_spec", "SignalShapeError", "ArgumentTypeError"]


def _looks_like_text(s: str) -> bool:
    if not ("\n" in s or "=" in s or not s.strip()):  # blank text: the parser says what a spec needs
        return False
    try:  # an existing file is a file, also with '=' in its path (outputs/seed=3/spec.stl)
        return not Path(s).is_file()
    except (OSError, ValueError):  # a name too long for the OS, a NUL: text
        return True


class Spec:
    """A checked specification with robustness, verdicts and traces for numpy or torch signals.

    Build it with :func:`load_spec`. ``spec.core`` is the engine's :class:`stlctl.spec.Spec`
    (``formula``, ``task``, ``safety``, ``barriers``, ...).
    """

    def __init__(self, core: Any, robot: Any = None, dims: dict[str, int] | None = None) -> None:
        self.core, self.robot, self._dims = core, robot, dict(dims or {})
        self._compiled: dict[tuple, Any] = {}

    # ------------------------------------------------------------ what the spec is
    @property
    def horizon(self) -> int:
        """Steps after t = 0 the formula reads: a trace needs ``horizon + 1`` samples."""
        return self.core.horizon

    @property
    def signals(self) -> dict[str, int]:
        """The signals the formula reads, name -> dimension (a free name without a declared one: 1)."""
        return {n: self._dims.get(n, 1) for n in sorted(self.core.signals)}

    @property
    def dt(self) -> float | None:
        return self.core.dt

    @property
    def name(self) -> str:
        return self.core.name

    def text(self) -> str:
        """The checked formula ``task and safety`` as text (intervals in steps)."""
        return self.core.text()

    def __repr__(self) -> str:
        return f"Spec({self.name!r}, horizon={self.horizon}, signals={self.signals})"

    # Pickling (a spec sent to a spawned process, a ProcessPoolExecutor): the compiled modules hold
    # lambdas and a robot's signal maps are closures, so a spec travels as its checked formula and
    # the robot's descriptor path, and is rebuilt on arrival.
    def __getstate__(self) -> dict[str, Any]:
        return {"core": self.core, "dims": self._dims, "robot": None if self.robot is None else str(self.robot.path)}

    def __setstate__(self, state: dict[str, Any]) -> None:
        robot = state["robot"]
        if robot is not None:
            from stlctl.robots.descriptor import load_robot

            robot = load_robot(Path(robot))
        self.__init__(state["core"], robot, state["dims"])  # type: ignore[misc]

    # ------------------------------------------------------------ evaluation
    def robustness(self, signals: Any, semantics: str = "classical", strict_until: bool = False, *,
                   nu: float = 5.0, temperature: float = 10.0) -> Any:
        """Robustness at t = 0: ``float`` / ``numpy (B,)`` / torch tensor, as the input (module doc).

        ``semantics``: ``classical`` (min/max), ``sound`` (Varnai–Dimarogonas, ``nu``) or ``lse``
        (logsumexp, ``temperature``); ``strict_until``: rtamt's strict Until.
        """
        sig, kind = self._prepare(signals)
        out = self._module(semantics, strict_until, nu, temperature)(sig)
        return self._result(out, kind)

    def trace(self, signals: Any, semantics: str = "classical", strict_until: bool = False, *,
              nu: float = 5.0, temperature: float = 10.0) -> Any:
        """Robustness over time ``rho(phi, t)``, ``t = 0 .. T - horizon``: ``(T-hrz,)`` or ``(B, T-hrz)``."""
        sig, kind = self._prepare(signals)
        out = self._module(semantics, strict_until, nu, temperature).traces(sig)["root"]
        return self._result(out, kind)

    def satisfied(self, signals: Any, strict_until: bool = False) -> Any:
        """The Boolean verdict at t = 0: ``bool`` for one trace, ``numpy bool (B,)`` for a batch.

        The Boolean semantics (:mod:`stlctl.spec.verdict`): it agrees with the sign of the classical
        robustness, and at exactly 0 a non-strict comparison (``>=``, ``<=``, ``in``) holds.
        """
        from stlctl.spec.verdict import satisfied

        sig, kind = self._prepare(signals)
        out = satisfied(self.core.formula, sig, flag("strict_until", strict_until)).detach().cpu().numpy().astype(bool)
        return bool(out[0]) if kind[1] else out

    # ------------------------------------------------------------ helpers
    def _module(self, semantics: str, strict_until: bool, nu: float, temperature: float) -> Any:
        if not all(isinstance(v, Real) and not isinstance(v, bool) for v in (nu, temperature)):
            raise ArgumentTypeError(f"nu and temperature must be numbers, got {nu!r} and {temperature!r}")
        strict_until = flag("strict_until", strict_until)
        key = (semantics, strict_until, float(nu), float(temperature))
        if key not in self._compiled:
            from stlctl.spec.robustness import compile_formula

            self._compiled[key] = compile_formula(self.core.formula, semantics, nu=nu, temperature=temperature,
                                                  strict_until=strict_until)
        return self._compiled[key]

    def _prepare(self, signals: Any) -> tuple[dict[str, Any], tuple[bool, bool]]:
        """``{name: tensor (B, T, d)}`` and ``(is_torch, unbatched)``."""
        import torch

        dims, hint = self.signals, ""
        if not dims and (isinstance(signals, Mapping) or self.robot is None):  # reads no signal (task = true):
            if isinstance(signals, Mapping) and not signals:                     # any one given carries B and T
                raise SignalShapeError("the spec reads no signal, but one is needed for the batch size and the "
                                       "length: give any one (a dict name -> array, or an array)")
            name, v = next(iter(signals.items())) if isinstance(signals, Mapping) else ("signals", signals)
            signals, dims = {name: v}, {name: _width(v) or 1}
        if not isinstance(signals, Mapping):
            if self.robot is not None and _width(signals) == self.robot.n_state != (
                    next(iter(dims.values())) if len(dims) == 1 else None):  # states, not the one signal
                return self._from_states(signals)
            if len(dims) == 1:
                signals = {next(iter(dims)): signals}
                if self.robot is not None:
                    hint = f"; or give the robot's states, (T, {self.robot.n_state})"
            elif self.robot is not None:
                return self._from_states(signals)
            else:
                raise SignalShapeError(f"the spec reads {len(dims)} signals ({', '.join(dims)}): "
                                       "pass a dict name -> array")
        missing = [n for n in dims if n not in signals]
        if missing:
            given = ", ".join(map(str, signals)) or "none"  # keys need not be str (a user's {1: x})
            raise SignalShapeError(f"missing signal(s) {', '.join(missing)} (given: {given})")
        kinds = {isinstance(signals[n], torch.Tensor) for n in dims}
        if len(kinds) > 1:
            raise SignalShapeError("signals mix numpy arrays and torch tensors: give one kind")
        is_torch = kinds.pop() if kinds else False
        out, unbatched = {}, set()
        for n, d in dims.items():
            out[n], one = as_batch(n, signals[n], d, hint)
            unbatched.add(one)
        if len(unbatched) > 1:
            raise SignalShapeError("some signals are batched (B, T, d) and some are not: give one form")
        self._check_length(out)
        return out, (is_torch, unbatched.pop() if unbatched else True)

    def _from_states(self, states: Any) -> tuple[dict[str, Any], tuple[bool, bool]]:
        import torch

        is_torch = isinstance(states, torch.Tensor)
        x = _as_tensor(f"{self.robot.name} states", states)
        n = self.robot.n_state
        if x.ndim not in (2, 3) or x.shape[-1] != n:
            raise SignalShapeError(f"robot {self.robot.name} states: expected (T, {n}) or (B, T, {n}), "
                                   f"got {tuple(x.shape)}")
        unbatched = x.ndim == 2
        sig = self.robot.signals_of(x[None] if unbatched else x)
        sig = {k: sig[k] for k in self.signals} or dict(list(sig.items())[:1])  # one carries B, T if none is read
        self._check_length(sig)
        return sig, (is_torch, unbatched)

    def _check_length(self, sig: dict[str, Any]) -> None:
        lengths = {tuple(v.shape[:2]) for v in sig.values()}
        if len(lengths) > 1:
            raise SignalShapeError(f"signals differ in batch size or length: {sorted(lengths)}")
        if sig:
            T = next(iter(sig.values())).shape[1]
            if self.horizon + 1 > T:
                raise SignalShapeError(f"the formula's horizon is {self.horizon} steps, so a trace needs "
                                       f"{self.horizon + 1} samples; got {T}")

    @staticmethod
    def _result(out: Any, kind: tuple[bool, bool]) -> Any:
        is_torch, unbatched = kind
        if is_torch:
            return out[0] if unbatched else out
        arr = out.detach().cpu().numpy()
        if unbatched:
            return float(arr[0]) if arr.ndim == 1 else arr[0]
        return arr


def load_spec(path_or_text: str | Path, robot: Any = None, dt: float | None = None, *,
              signals: dict[str, int] | None = None) -> Spec:
    """A checked :class:`Spec` from a file, a packaged spec's name, or spec text.

    ``path_or_text``: a :class:`~pathlib.Path` or an existing file; a name such as
    ``"point_mass_reach"`` (looked up in ./specs, $STLCTL_SPECS, then the packaged specs); or the
    text itself (anything with a newline or ``=``). ``robot``: a name, a descriptor path or a
    loaded robot; it gives the signals and ``dt`` (``dt`` overrides). Without a robot, free names
    are scalar signals unless ``signals`` gives their dimensions (``{"p": 2}``).

    Any formula loads: the safety filter's restriction on ``safety`` applies only where a filter
    is built (``stlctl check --robot``, ``stlctl train``).
    """
    from stlctl.resources import find_spec
    from stlctl.spec import SpecError, parse_spec
    from stlctl.spec.files import read_spec_text

    if not isinstance(path_or_text, str | Path):
        raise ArgumentTypeError(f"load_spec: expected a path, a spec's name or spec text (str or Path), got "
                                f"{type(path_or_text).__name__}")
    if signals is not None and not (isinstance(signals, Mapping) and all(
            isinstance(k, str) and isinstance(v, Integral) and not isinstance(v, bool) and v >= 1
            for k, v in signals.items())):
        raise ArgumentTypeError(f"load_spec: signals must map names to dimensions >= 1 ({{'p': 2}}), got {signals!r}")
    signals = None if signals is None else {k: int(v) for k, v in signals.items()}
    rob = _robot(robot)
    if rob is None and signals is not None:  # declared dimensions; other free names stay scalar signals
        from stlctl.spec.terms import OpenSignals

        signals = OpenSignals(signals)
    if rob is not None:  # the robot's signals come from its states: signals= may only agree with them
        own = rob.signal_dims()
        clash = {k: v for k, v in (signals or {}).items() if own.get(k) != v}
        if clash:
            raise SignalShapeError(f"load_spec: signals={clash} does not match robot {rob.name}, whose signals "
                                   f"are its own ({', '.join(f'{k} ({d})' for k, d in own.items())}); give "
                                   "signals= without a robot")
        signals, dt = own, rob.dt if dt is None else dt
    if isinstance(path_or_text, str) and _looks_like_text(path_or_text):
        text, name = path_or_text, "<spec>"
    else:
        path = find_spec(path_or_text) if isinstance(path_or_text, str) else Path(path_or_text)
        if path is None:
            raise SpecError(f"no such spec: {path_or_text} (not a file, and no spec of that name in ./specs, "
                            "$STLCTL_SPECS or the packaged specs)")
        text, name = read_spec_text(path), str(path)  # a directory, binary or huge file: one located error
    return Spec(parse_spec(text, name, signals, dt, for_filter=False), rob, signals)


def _robot(robot: Any) -> Any:
    if robot is None or hasattr(robot, "signal_dims"):
        return robot
    if not isinstance(robot, str | Path):
        raise ArgumentTypeError(f"robot: expected a name, a descriptor path or a robot, got {type(robot).__name__}")
    from stlctl.robots.descriptor import load_robot

    return load_robot(robot)
