"""The one settings mechanism: typed fields with help and checks, overrides, validation, a listing.

Every config class (``TrainConfig`` and the sections it nests) is a frozen dataclass whose
fields are declared with :func:`setting`: a default, a one-line help, and optionally a check.
This module knows nothing about what the settings mean; it walks the dataclasses:

* :func:`apply` lays a nested override mapping (a descriptor's ``train:`` section, ``--set``
  options, a run's ``config.yaml``) over a config, coercing YAML values to the field's type
  (ints for floats, lists for tuples), and names the key of anything unknown or ill-typed;
* :func:`validate` runs every field's check, so a bad value anywhere is found before any work
  starts (config classes call it from ``__post_init__``, so a direct construction is checked too);
* :func:`describe` lists every key with its default, resolved value and help (``stlctl settings``);
* :func:`parse_sets` turns ``--set key=value`` strings into the nested mapping.

Keys that once existed and had no effect are listed in a config class's ``REMOVED`` mapping
(``{"seed": "why"}``): an override naming one is refused with the reason; a stored
``config.yaml`` that still holds one is read without it (``apply(..., stored=True)``).
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

import yaml

from stlctl.errors import UserError

C = TypeVar("C")
Check = Callable[[Any], str | None]  # returns what is wrong with a value, or None


class SettingsError(UserError, ValueError):
    """A setting that does not exist, has the wrong type, or a value outside its range."""


def setting(default: Any, help: str, check: Check | None = None) -> Any:  # noqa: A002 - the natural name
    """A config field: ``default`` (immutable), ``help`` for listings, ``check`` for validation."""
    if isinstance(default, (list, dict, set)):
        raise TypeError("use an immutable default (a tuple)")
    return field(default=default, metadata={"help": help, "check": check})


def section(cls: type, help: str) -> Any:  # noqa: A002
    """A nested config class as a field (``TrainConfig.model``)."""
    return field(default_factory=cls, metadata={"help": help})


# ---------------------------------------------------------------- checks
def at_least(lo: float) -> Check:
    return lambda v: None if v >= lo else f"must be >= {lo:g}, got {v!r}"


def positive(v: Any) -> str | None:
    return None if v > 0 else f"must be > 0, got {v!r}"


def between(lo: float, hi: float, *, open_lo: bool = False, open_hi: bool = False) -> Check:
    def check(v: Any) -> str | None:
        ok = (v > lo if open_lo else v >= lo) and (v < hi if open_hi else v <= hi)
        return None if ok else f"must be in {'(' if open_lo else '['}{lo:g}, {hi:g}{')' if open_hi else ']'}, got {v!r}"
    return check


def one_of(*choices: str) -> Check:
    return lambda v: None if v in choices else f"expected one of {', '.join(choices)}, got {v!r}"


# ---------------------------------------------------------------- walking the dataclasses
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _is_section(hint: Any) -> bool:
    return isinstance(hint, type) and dataclasses.is_dataclass(hint)


def apply(cfg: C, overrides: dict[str, Any] | None, where: str = "", stored: bool = False) -> C:
    """A copy of ``cfg`` with a nested override mapping applied and validated.

    ``where`` prefixes messages (``robots/x.yaml: train``); ``stored`` skips keys listed as
    removed instead of refusing them (reading an old run's ``config.yaml``)."""
    if not overrides:
        return cfg
    if not isinstance(overrides, dict):
        raise SettingsError(f"{where or 'settings'}: expected a mapping of settings, got {overrides!r}")
    cls = type(cfg)
    hints, removed = _hints(cls), getattr(cls, "REMOVED", {})
    names = [f.name for f in dataclasses.fields(cfg)]  # type: ignore[arg-type]
    prefix = f"{where}." if where else ""
    clean: dict[str, Any] = {}
    for key, value in overrides.items():
        if key in removed:
            if stored:
                continue
            raise SettingsError(f"{prefix}{key}: this setting was removed: {removed[key]}")
        if key not in names:
            if stored:  # written by another version; reading an old run must not fail on it
                continue
            raise SettingsError(f"{where + ': ' if where else ''}unknown setting {key!r} "
                                f"(known: {', '.join(sorted(names))})")
        hint = hints[key]
        if _is_section(hint):
            clean[key] = apply(getattr(cfg, key), value, f"{prefix}{key}", stored)
        else:
            clean[key] = coerce(hint, value, f"{prefix}{key}")
    try:
        return dataclasses.replace(cfg, **clean)  # type: ignore[type-var]
    except SettingsError as exc:  # the section's own check, named from the top
        raise SettingsError(f"{prefix}{exc}") from None


def coerce(hint: Any, value: Any, key: str) -> Any:
    """``value`` as the field type ``hint`` (YAML gives lists for tuples, ints for floats)."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (types.UnionType, typing.Union):
        if value is None and type(None) in args:
            return None
        inner = [a for a in args if a is not type(None)]
        return coerce(inner[0], value, key)
    if hint is bool and isinstance(value, bool):
        return value
    if hint is int and isinstance(value, int) and not isinstance(value, bool):
        return value
    if hint is float and isinstance(value, str):
        # YAML 1.1 reads 1e-3 (no dot) as text; a user writing --set improve.lr=1e-3 means a number.
        with contextlib.suppress(ValueError):
            value = float(value)
    if hint is float and isinstance(value, (int, float)) and not isinstance(value, bool):
        if not math.isfinite(value):
            raise SettingsError(f"{key}: expected a finite number, got {value!r}")
        return float(value)
    if hint is str and isinstance(value, str):
        return value
    if origin is tuple and isinstance(value, (list, tuple, dict)):
        if isinstance(value, dict):  # (name, value) pairs written as a mapping
            value = list(value.items())
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(coerce(args[0], v, key) for v in value)
        if len(args) == len(value):
            return tuple(coerce(a, v, key) for a, v in zip(args, value, strict=True))
    if hint is Any:
        return value
    name = getattr(hint, "__name__", None) or str(hint).replace("typing.", "")
    raise SettingsError(f"{key}: expected {name}, got {value!r}")


def validate(cfg: Any, where: str = "") -> None:
    """Run every field's check (nested sections included); the first failure raises, named by key."""
    prefix = f"{where}." if where else ""
    for f in dataclasses.fields(cfg):
        value = getattr(cfg, f.name)
        if dataclasses.is_dataclass(value):
            validate(value, f"{prefix}{f.name}")
            continue
        check = f.metadata.get("check")
        problem = check(value) if check is not None else None
        if problem:
            raise SettingsError(f"{prefix}{f.name}: {problem}")


def to_plain(cfg: Any) -> dict[str, Any]:
    """The nested mapping of a config (tuples as lists): what ``config.yaml`` records."""
    def conv(x: Any) -> Any:
        if isinstance(x, (tuple, list)):
            return [conv(v) for v in x]
        if isinstance(x, dict):
            return {k: conv(v) for k, v in x.items()}
        return x

    return conv(dataclasses.asdict(cfg))


@dataclass(frozen=True)
class Row:
    """One line of a settings listing."""

    key: str
    default: Any
    value: Any
    help: str

    @property
    def changed(self) -> bool:
        return self.value != self.default


def describe(cfg: Any, defaults: Any | None = None, where: str = "") -> list[Row]:
    """Every key of ``cfg`` (dotted, in declaration order) with its default, value and help."""
    defaults = defaults if defaults is not None else type(cfg)()
    rows: list[Row] = []
    for f in dataclasses.fields(cfg):
        key = f"{where}{f.name}"
        value, default = getattr(cfg, f.name), getattr(defaults, f.name)
        if dataclasses.is_dataclass(value):
            rows += describe(value, default, f"{key}.")
        else:
            rows.append(Row(key, default, value, f.metadata.get("help", "")))
    return rows


def parse_sets(sets: list[str]) -> dict[str, Any]:
    """``["model.lr=1e-3", "cycles=3"]`` -> nested dict, values parsed as YAML scalars."""
    out: dict[str, Any] = {}
    for item in sets:
        if "=" not in item:
            raise SettingsError(f"--set {item!r}: expected KEY=VALUE, e.g. --set improve.n_rollouts=100")
        key, value = item.split("=", 1)
        parts = key.strip().split(".")
        d = out
        for p in parts[:-1]:
            d = d.setdefault(p, {})
            if not isinstance(d, dict):
                raise SettingsError(f"--set {item!r}: {p} is a setting, not a section")
        try:
            d[parts[-1]] = yaml.safe_load(value)
        except yaml.YAMLError as exc:  # its text spans lines (a caret under the value): the problem only
            why = getattr(exc, "problem", None) or str(exc).splitlines()[0]
            raise SettingsError(f"--set {item!r}: the value is not valid YAML ({why})") from None
    return out
