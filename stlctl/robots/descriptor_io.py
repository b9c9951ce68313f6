"""Reading a descriptor file and its numbers, with errors that name the file and the key."""

from __future__ import annotations

import math
from fractions import Fraction
from pathlib import Path
from typing import Any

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


def non_finite(node: Any, key: str = "") -> tuple[str, float] | None:
    """The dotted key and value of the first NaN or infinite number (YAML ``.nan`` / ``.inf``)."""
    if isinstance(node, float) and not math.isfinite(node):
        return key, node
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for k, v in items:
        found = non_finite(v, f"{key}[{k}]" if isinstance(k, int) else (f"{key}.{k}" if key else str(k)))
        if found is not None:
            return found
    return None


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
