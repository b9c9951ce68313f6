"""Reading a descriptor file and its numbers, with errors that name the file and the key."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path
from typing import Any

import yaml

from stlctl.robots.errors import DescriptorError


def read_text(path: Path) -> str:
    """The descriptor's text: UTF-8 (a BOM dropped); a directory or another encoding is a DescriptorError."""
    if path.is_dir():
        raise DescriptorError(path, "", "is a directory, not a descriptor file")
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise DescriptorError(path, "", f"cannot read: {exc.strerror or exc}") from None
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raise DescriptorError(path, "", f"not UTF-8 text (invalid byte 0x{data[exc.start]:02x} at byte offset "
                              f"{exc.start}); save it as UTF-8") from None


def non_finite(node: Any, key: str = "", seen: set[int] | None = None) -> tuple[str, float] | None:
    """The dotted key and value of the first NaN or infinite number (YAML ``.nan`` / ``.inf``)."""
    if isinstance(node, float) and not math.isfinite(node):
        return key, node
    seen = set() if seen is None else seen
    if isinstance(node, (dict, list)):  # a container shared through a YAML alias: looked at once
        if id(node) in seen:
            return None
        seen.add(id(node))
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        found = non_finite(v, f"{key}[{k}]" if isinstance(k, int) else (f"{key}.{k}" if key else str(k)), seen)
        if found is not None:
            return found
    return None


def first_unknown(mapping: Any, known: set[str] | tuple[str, ...]) -> Any:
    """The first key of ``mapping`` (sorted, YAML keys may be numbers) that is not in ``known``, or None."""
    unknown = sorted(set(mapping) - set(known), key=str)
    return unknown[0] if unknown else None


def number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool):
        raise DescriptorError(path, key, f"expected a number, got {value!r}")
    if isinstance(value, (int, float)):
        if not math.isfinite(value):
            raise DescriptorError(path, key, f"must be a finite number, got {value}")
        return float(value)
    if isinstance(value, str):
        try:  # fractions such as "1/6" keep dt exact enough for seconds -> steps
            return float(Fraction(value.replace(" ", "")))
        except (ValueError, ZeroDivisionError, OverflowError):
            pass
    raise DescriptorError(path, key, f"expected a number, got {value!r}")


def yaml_problem(node: Any, key: str = "", seen: set[int] | None = None,
                 path: tuple[int, ...] = ()) -> tuple[str, str] | None:
    """``(dotted key, message)`` for the first key written twice in one mapping, or an alias that
    contains itself, in a composed YAML document; None if there is neither. ``yaml.safe_load``
    silently keeps the last of two equal keys (a second ``dt:`` or a control listed twice would
    change the robot without a word), and a recursive alias would recurse forever later. A node
    shared through an alias is checked once, so alias bombs stay linear."""
    seen = set() if seen is None else seen
    if id(node) in path:
        return key, "refers to itself (a recursive YAML alias)"
    if id(node) in seen:
        return None
    seen.add(id(node))
    path = (*path, id(node))
    if isinstance(node, yaml.MappingNode):
        lines: dict[Any, int] = {}
        for k, v in node.value:
            name = k.value if isinstance(k, yaml.ScalarNode) else None
            sub = f"{key}.{name}" if key else str(name)
            if name is not None and name != "<<":
                if name in lines:
                    return sub, f"given twice (lines {lines[name]} and {k.start_mark.line + 1}); keep one"
                lines[name] = k.start_mark.line + 1
            found = yaml_problem(v, sub, seen, path)
            if found is not None:
                return found
    elif isinstance(node, yaml.SequenceNode):
        for i, v in enumerate(node.value):
            found = yaml_problem(v, f"{key}[{i}]", seen, path)
            if found is not None:
                return found
    return None
