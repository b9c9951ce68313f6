"""A descriptor's ``signals:`` section -> differentiable torch functions of the state.

Each signal is exactly one of

* ``{state: [names]}``: components picked by state name;
* ``{slice: [start, stop]}``: state indices ``[start, stop)``;
* ``{map: NAME, ...args}``: an output map. The descriptor's system is asked first (a
  :class:`~stlctl.robots.system.System` subclass may carry ``signal_maps``, e.g. the URDF arm's
  ``link_position``), then the global registry (``register_signal_map``). The map's ``make`` is
  called as ``make(ctx, **args)`` with a :class:`MapContext`, so maps may depend on anything the
  descriptor says (params, the system's own keys such as a URDF's kinematic chain).
"""

from __future__ import annotations

import inspect
import re
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from stlctl.errors import UserError
from stlctl.robots.system import SignalFn, SignalMap

ErrFn = Callable[[str, str], Exception]  # (key, message) -> the error to raise
NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")  # a name in the spec grammar (spec/grammar.lark)
# The words spec/grammar.lark reads as operators, never as names: a signal called `F` or `in` could
# never be mentioned by a spec (tests/test_descriptor_strict.py checks the parser agrees).
SPEC_KEYWORDS = ("and", "or", "not", "implies", "in", "U", "until", "F", "eventually", "G", "always",
                 "true", "false")


@dataclass(frozen=True)
class SignalDef:
    """One signal a spec can use: ``fn(states (..., n)) -> (..., dim)``, differentiable."""

    name: str
    dim: int
    fn: SignalFn = field(repr=False, compare=False)
    source: str = ""  # human description, e.g. "state[0:2]" or "map link_position"


@dataclass(frozen=True)
class MapContext:
    """What a signal map may read about the descriptor it is made for."""

    path: Path
    state_names: tuple[str, ...]
    params: dict[str, Any]
    extra: dict[str, Any]  # the system's own top-level keys, as its validate_extra returned them


def index_fn(idx: list[int]) -> SignalFn:
    """``states[..., idx]`` as a torch function (the index tensor follows the states' device)."""
    index = torch.tensor(idx, dtype=torch.long)

    def fn(states: torch.Tensor) -> torch.Tensor:
        return states.index_select(-1, index.to(states.device))

    return fn


def parse_signals(sigs: Any, ctx: MapContext, maps: Mapping[str, SignalMap], err: ErrFn,
                  system_maps: Mapping[str, SignalMap] | None = None) -> dict[str, SignalDef]:
    """Validate ``sigs`` (the raw ``signals:`` mapping); ``err(key, msg)`` builds the error raised."""
    if not isinstance(sigs, dict) or not sigs:
        raise err("signals", "expected a mapping name -> {state|slice|map}")
    states = ctx.state_names
    merged = {**maps, **(system_maps or {})}  # the system's own maps win over global names
    out: dict[str, SignalDef] = {}
    for name, spec in sigs.items():
        key = f"signals.{name}"
        if not isinstance(name, str) or not NAME.fullmatch(name):
            raise err(key, f"{name!r} is not a name a spec can use (letters, digits and _, not starting "
                      "with a digit)")
        if name in SPEC_KEYWORDS:
            raise err(key, f"{name!r} is a keyword of the spec language, so no spec could name this signal; "
                      "rename it")
        if not isinstance(spec, dict) or len(set(spec) & {"state", "slice", "map"}) != 1:
            raise err(key, "expected exactly one of {state: [names]}, {slice: [start, stop]}, {map: NAME}")
        kind = "state" if "state" in spec else "slice" if "slice" in spec else "map"
        if kind != "map" and set(spec) != {kind}:  # a map's other keys are its arguments; here they would be ignored
            extra = sorted(set(spec) - {kind}, key=str)[0]
            raise err(f"{key}.{extra}", f"unknown key for a {{{kind}: ...}} signal (only a map takes arguments)")
        if "state" in spec:
            comps = spec["state"] if isinstance(spec["state"], list) else [spec["state"]]
            if not comps:
                raise err(f"{key}.state", "expected a non-empty list of state names")
            bad = [c for c in comps if c not in states]
            if bad:
                raise err(f"{key}.state", f"unknown state {bad[0]!r} (states: {', '.join(states)})")
            idx = [states.index(c) for c in comps]
            out[name] = SignalDef(name, len(idx), index_fn(idx), f"state[{', '.join(comps)}]")
        elif "slice" in spec:
            sl = spec["slice"]
            if (not isinstance(sl, list) or len(sl) != 2
                    or not all(isinstance(v, int) and not isinstance(v, bool) for v in sl)
                    or not 0 <= sl[0] < sl[1] <= len(states)):
                raise err(f"{key}.slice", f"expected [start, stop] with 0 <= start < stop <= {len(states)}")
            idx = list(range(sl[0], sl[1]))
            out[name] = SignalDef(name, len(idx), index_fn(idx), f"state[{sl[0]}:{sl[1]}]")
        else:
            mname = spec["map"]
            if not isinstance(mname, str) or mname not in merged:
                raise err(f"{key}.map", f"unknown signal map {mname!r} (known: {', '.join(sorted(merged))})")
            args = {k: v for k, v in spec.items() if k != "map"}
            takes = _arguments(merged[mname].make)
            bad = [] if takes is None else sorted(set(args) - set(takes), key=str)
            if bad:  # a misspelt `ofset:` said "link_position() got an unexpected keyword argument 'ofset'"
                raise err(f"{key}.{bad[0]}", f"unknown argument for map {mname!r} (it takes: "
                          f"{', '.join(takes or []) or 'none'})")
            try:
                dim, fn = merged[mname].make(ctx, **args)
            except UserError:  # already names its file and key
                raise
            except (TypeError, ValueError, KeyError) as exc:
                raise err(key, f"bad arguments for map {mname!r}: {_reason(exc)}") from None
            out[name] = SignalDef(name, dim, fn, f"map {mname}")
    return out


def _arguments(make: Callable[..., Any]) -> list[str] | None:
    """The keyword arguments a map's ``make(ctx, ...)`` takes, or None when it takes any (``**args``)."""
    try:
        params = list(inspect.signature(make).parameters.values())[1:]
    except (TypeError, ValueError):  # a builtin or C function: let the call tell
        return None
    if any(p.kind is p.VAR_KEYWORD for p in params):
        return None
    return [p.name for p in params if p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]


def _reason(exc: Exception) -> str:
    # KeyError's str() is the repr of its key; say which name was unknown instead.
    return f"unknown name {exc.args[0]!r}" if isinstance(exc, KeyError) and exc.args else str(exc)
