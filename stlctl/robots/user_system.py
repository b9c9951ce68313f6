"""The adapter between a user's system class and stlctl's :class:`~stlctl.robots.system.System`.

:func:`wrap` turns a class following the small protocol of :mod:`stlctl.robots.plugins` into a
``System`` subclass: controls are clipped to the descriptor's box before the user's ``step`` sees
them, every returned state is checked (shape ``(n,)``, finite), ``reset`` may return ``None``, and
``sample_initial_state`` falls back to the descriptor's uniform ``init``. When the descriptor loads,
:meth:`UserSystem.check_descriptor` builds the system once, resets it to a sampled start and takes
one step with the middle of the control box, so a wrong class fails at ``stlctl check`` with a
message naming the file and ``system``, not in the middle of training.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import sys
import sysconfig
import traceback
from collections.abc import Callable
from pathlib import Path
from typing import Any, ClassVar

import numpy as np
import torch

from stlctl.errors import UserError
from stlctl.robots.errors import DescriptorError
from stlctl.robots.randomness import RunRandomness, watch
from stlctl.robots.system import SignalFn, SignalMap, System, sample_init
from stlctl.robots.user_state import BadState, as_state

REQUIRED = ("reset", "step")


class UserSystemError(UserError):
    """A user's system returned a state stlctl cannot use (wrong shape, NaN) while running."""


def describe(exc: BaseException) -> str:
    """``Type: message (file:line)`` of an exception from user code, at its innermost frame in the
    user's files: not stlctl's, Python's or importlib's own (a call with the wrong arguments fails in
    stlctl's frame: no place then), and if possible not an installed library's (numpy's)."""
    text = f"{type(exc).__name__}: {exc}"
    if isinstance(exc, SyntaxError):  # its message already says file and line
        return text
    paths = sysconfig.get_paths()
    theirs = (os.path.join(Path(__file__).resolve().parents[1], ""), os.path.join(paths["stdlib"], ""), "<")
    frames = [f for f in traceback.extract_tb(exc.__traceback__) if not f.filename.startswith(theirs)]
    libs = (os.path.join(paths["purelib"], ""), os.path.join(paths["platlib"], ""))
    mine = [f for f in frames if not f.filename.startswith(libs)] or frames
    if mine:
        text += f" ({mine[-1].filename}:{mine[-1].lineno})"
    return text


def to_stderr() -> contextlib.AbstractContextManager[Any]:
    """Around the user's code: what it prints goes to stderr, so stdout keeps the one JSON document of
    ``--json`` (``stlctl check``, ``robots``, ``eval``), as PyBullet's own messages do."""
    return contextlib.redirect_stdout(sys.stderr)


def wrap(user_cls: type, label: str) -> type[System]:
    """A ``System`` subclass driving ``user_cls`` (``label`` names it in messages)."""
    keys = getattr(user_cls, "descriptor_keys", ())
    keys = (keys,) if isinstance(keys, str) else keys  # ("mass") is a text, not a tuple: the key, not m, a, s
    attrs: dict[str, Any] = {"user_cls": user_cls, "label": label, "descriptor_keys": tuple(keys)}
    if hasattr(user_cls, "validate_extra"):  # the user's own top-level keys (see descriptor.py)
        attrs["validate_extra"] = staticmethod(_checked_validate_extra(user_cls.validate_extra, label))
    return type(f"UserSystem[{user_cls.__name__}]", (UserSystem,), attrs)


def _checked_validate_extra(fn: Callable[[Any], Any], label: str) -> Callable[[Any], Any]:
    """The user's ``validate_extra(ctx)``: its DescriptorErrors pass through; anything else it raises (a
    ValueError from ``float(ctx.extra["mass"])``) is an error on ``system`` saying where, as for
    ``check_descriptor``, not a traceback."""
    def validate(ctx: Any) -> Any:
        try:
            with to_stderr():
                return fn(ctx)
        except UserError:
            raise
        except Exception as exc:  # noqa: BLE001 - a bug or an unchecked value in the user's code
            raise DescriptorError(ctx.path, "system", f"{label}: validate_extra failed: {describe(exc)}") from None

    return validate


class UserSystem(System):
    """Runs a user's class; see the module doc. Subclassed per user class by :func:`wrap`."""

    user_cls: ClassVar[type]
    label: ClassVar[str]
    draws_random: ClassVar[bool] = True  # from numpy's, Python's or torch's global generators: set by the probe

    def __init__(self, robot: Any) -> None:
        super().__init__(robot)
        self.n = robot.n_state
        self.randomness: RunRandomness | None = None  # until the first run: the global generators as they are
        self.inner = self._user("construction", self.user_cls, robot)

    def seed_run(self, seed: int) -> None:  # the run's own streams for what the user's code draws (randomness.py)
        self.randomness = RunRandomness(seed) if self.draws_random else None

    def _user(self, what: str, fn: Callable[..., Any], *args: Any) -> Any:
        """``fn(*args)`` in the user's code. What it raises is the user's, not stlctl's: a
        UserSystemError naming the system, the call and the user's line (one line from the CLI, also
        from an evaluation worker; the original exception is its ``__cause__``)."""
        own = self.randomness.active() if self.randomness is not None else contextlib.nullcontext()
        try:
            with to_stderr(), own:
                return fn(*args)
        except UserError:
            raise
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - anything the user's code raises
            raise UserSystemError(f"system {self.label}: {what} failed: {describe(exc)}") from exc

    def _state(self, value: Any, what: str) -> np.ndarray:
        try:
            return as_state(value, self.robot.state_names)
        except BadState as exc:
            raise UserSystemError(f"system {self.label}: {what} {exc}") from None

    def reset(self, x0: np.ndarray) -> np.ndarray:
        x0 = self._state(x0, "the initial state")
        out = self._user("reset(x0)", self.inner.reset, x0.copy())
        return x0 if out is None else self._state(out, "reset")

    def step(self, u: np.ndarray) -> np.ndarray:
        return self._state(self._user("step(u)", self.inner.step, self.clip(u)), "step")

    def sample_initial_state(self, rng: np.random.Generator) -> np.ndarray:
        sampler = getattr(self.inner, "sample_initial_state", None)
        if sampler is None:
            return sample_init(self.robot.init, rng)
        return self._state(self._user("sample_initial_state(rng)", sampler, rng), "sample_initial_state")

    def render(self, path: Path, regions: list[Any] | None = None, width: int = 960, height: int = 720) -> Path:
        draw = getattr(self.inner, "render", None)
        if draw is None:
            raise NotImplementedError(f"system {self.label} cannot render (it has no render(path, regions, "
                                      "width, height) method)")
        out = self._user("render", draw, Path(path), regions or [], width, height)
        out = Path(path) if out is None else Path(out)
        if not out.is_file():  # else `robots show` would report a file that is not there
            raise UserSystemError(f"system {self.label}: render(path, ...) wrote no file at {out}")
        return out

    def close(self) -> None:
        closer = getattr(self.inner, "close", None)
        if closer is not None:
            self._user("close()", closer)

    # ------------------------------------------------------------ checks at load
    @classmethod
    def check_descriptor(cls, robot: Any) -> None:
        """Probe the class once (see the module doc); every failure is a DescriptorError on ``system``."""
        def fail(msg: str) -> DescriptorError:
            return DescriptorError(robot.path, "system", f"{cls.label}: {msg}")

        missing = [m for m in REQUIRED if not callable(getattr(cls.user_cls, m, None))]
        if missing:
            raise fail(f"missing method{'s' if len(missing) > 1 else ''} {', '.join(missing)} (a system needs "
                       "reset(x0) and step(u); see docs/robots.md)")
        if not hasattr(cls.user_cls, "sample_initial_state") and not {"low", "high"} <= set(robot.init):
            raise DescriptorError(robot.path, "init", "needs low and high (or the system class must define "
                                  "sample_initial_state(rng))")
        user_check = getattr(cls.user_cls, "check_descriptor", None)
        if user_check is not None:
            try:
                with to_stderr():
                    user_check(robot)
            except UserError:  # the user's own DescriptorErrors pass through unchanged
                raise
            except Exception as exc:  # noqa: BLE001 - a bug in the user's check: say where, no traceback
                raise fail(f"check_descriptor failed: {describe(exc)}") from None
        system, stage = None, "construction"
        try:
            system = cls(robot)
            stage = "the first reset/step"
            x0 = system.sample_initial_state(np.random.default_rng(0))
            with watch(drew := []):
                system.reset(x0)
                system.step((system.u_low + system.u_high) / 2)
            stage, probed, system = "close()", system, None
            # once seen drawing, always swapped: another descriptor of the same class (noise 0) must not undo it
            cls.draws_random = drew[0] or cls.__dict__.get("draws_random", False)
            probed.close()
        except DescriptorError:
            raise
        except UserError as exc:
            raise fail(str(exc).removeprefix(f"system {cls.label}: ")) from None
        except (Exception, SystemExit) as exc:  # noqa: BLE001 - the user's code failed (sys.exit too): say where
            raise fail(f"{stage} failed: {describe(exc)}") from None
        finally:
            if system is not None:  # failed before close(): release it, but report the first error
                with contextlib.suppress(Exception):
                    system.close()

    @classmethod
    def descriptor_signal_maps(cls, ctx: Any) -> dict[str, SignalMap]:
        """The class's own torch signal maps (``{map: NAME}`` looks here first), each checked on a
        state batch. ``ctx`` is the descriptor's MapContext (path, state_names, params)."""
        def fail(msg: str) -> DescriptorError:
            return DescriptorError(ctx.path, "system", f"{cls.label}: {msg}")

        provider = getattr(cls.user_cls, "signal_maps", None)
        if provider is None:
            return {}
        try:
            if callable(provider):
                takes = len(inspect.signature(provider).parameters)
                with to_stderr():
                    provider = provider(dict(ctx.params)) if takes >= 1 else provider()
        except Exception as exc:  # noqa: BLE001 - the user's code failed: say where, no traceback
            raise fail(f"signal_maps() failed: {describe(exc)}") from None
        if not isinstance(provider, dict):
            raise fail(f"signal_maps must give a dict name -> fn or (dim, fn), got {type(provider).__name__}")
        out = {}
        for name, entry in provider.items():
            fn = entry[1] if isinstance(entry, tuple) and len(entry) == 2 else entry
            if not callable(fn):
                raise fail(f"signal map {name!r} is neither a callable nor (dim, callable)")
            dim = _probe_map(fn, len(ctx.state_names), lambda msg, name=name: fail(f"signal map {name!r}: {msg}"))
            if isinstance(entry, tuple) and entry[0] != dim:
                raise fail(f"signal map {name!r} declares dim {entry[0]} but returns {dim} components")
            compute = None if _works_in_float32(fn, len(ctx.state_names), dim) else torch.float64
            out[name] = SignalMap(name, _maker(name, dim, _as_columns(fn, compute)), f"{cls.label} signal map")
        return out


def _probe_map(fn: SignalFn, n: int, fail: Any) -> int:
    """Dimension of a map's output, from a ``(2, 3, n)`` batch; it must keep the batch dimensions
    and, as training differentiates through it, give a result that depends on the states in torch
    (``.numpy()`` or ``.detach()`` inside failed only then, reported as a bug in stlctl)."""
    try:
        y = fn(torch.zeros(2, 3, n, dtype=torch.float64, requires_grad=True))
    except Exception as exc:  # noqa: BLE001
        raise fail(f"failed on a (2, 3, {n}) batch of states that requires grad: {describe(exc)}") from None
    if not isinstance(y, torch.Tensor):
        raise fail(f"returned {type(y).__name__}, not a torch tensor (signal maps must be torch functions)")
    if not y.requires_grad:
        raise fail("is not differentiable in the state: its result does not depend on the states through torch "
                   "operations (no .numpy(), .detach(), .item() or torch.no_grad inside)")
    if tuple(y.shape) == (2, 3):
        dim = 1
    elif y.dim() != 3 or tuple(y.shape[:2]) != (2, 3):
        raise fail(f"states of shape (2, 3, {n}) gave shape {tuple(y.shape)}; expected (2, 3, dim) or (2, 3)")
    else:
        dim = int(y.shape[-1])
    for lead in ((), (4,)):  # stlctl also evaluates one state, and a batch of states, not only traces
        try:
            y = fn(torch.zeros(*lead, n, dtype=torch.float64))
            shape = tuple(y.shape)
        except Exception as exc:  # noqa: BLE001
            raise fail(f"failed on states of shape {(*lead, n)} (maps must take any shape (..., {n})): "
                       f"{describe(exc)}") from None
        if shape not in ((*lead, dim), lead if dim == 1 else None):
            raise fail(f"states of shape {(*lead, n)} gave shape {shape}; expected {(*lead, dim)} (maps must "
                       f"take any shape (..., {n}))")
    return dim


def _works_in_float32(fn: SignalFn, n: int, dim: int) -> bool:
    """Whether the map (which works on float64 states) also works on float32 ones, as policy training
    evaluates it: a float64 constant in a matmul (``s @ torch.as_tensor(np_array)``) fails there."""
    try:
        y = fn(torch.zeros(2, 3, n, dtype=torch.float32, requires_grad=True))
    except Exception:  # noqa: BLE001 - any failure: run the map in float64
        return False
    return isinstance(y, torch.Tensor) and y.requires_grad and tuple(y.shape) in ((2, 3, dim), (2, 3) if dim == 1
                                                                                  else None)


def _as_columns(fn: SignalFn, compute: torch.dtype | None = None) -> SignalFn:
    """``fn`` with a ``(..., dim)`` result in the states' dtype; run on states cast to ``compute`` if given
    (a map that works in float64 only; gradients flow through the casts)."""
    def cols(states: torch.Tensor) -> torch.Tensor:
        y = fn(states if compute is None else states.to(compute))
        y = y.unsqueeze(-1) if y.shape == states.shape[:-1] else y
        return y.to(states.dtype)  # float64 constants promote a float32 map's result (stacked with others later)

    return cols


def _maker(name: str, dim: int, fn: SignalFn) -> Any:
    def make(ctx: Any, **args: Any) -> tuple[int, SignalFn]:
        if args:
            raise TypeError(f"map {name!r} of a user system takes no arguments, got {', '.join(sorted(args))}")
        return dim, fn

    return make
