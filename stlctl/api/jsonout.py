"""Strict JSON for everything stlctl prints or writes with ``--json``.

Python's ``json`` writes ``NaN``, ``Infinity`` and ``-Infinity`` for non-finite floats, which no
JSON parser has to accept (``jq``, JavaScript, Go all reject them). stlctl's rule: a non-finite
number is written as ``null`` (a robustness of a formula without a ``safety`` part, a filter
margin of an inactive row, a spread that could not be computed), and the output is produced with
``allow_nan=False`` so that nothing else can slip through. numpy scalars and arrays become
numbers and lists, paths become strings.

>>> dumps({"rho": float("inf"), "ok": np.bool_(True), "x": np.array([1.0, np.nan])})
'{"rho": null, "ok": true, "x": [1.0, null]}'
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any

import numpy as np


def plain(x: Any) -> Any:
    """``x`` with non-finite floats as None and numpy / paths / tuples as JSON types, recursively."""
    if isinstance(x, dict):
        return {str(k): plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return plain(x.tolist())
    if isinstance(x, np.bool_ | bool):
        return bool(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, float | np.floating):
        v = float(x)
        return v if math.isfinite(v) else None
    if isinstance(x, Path):
        return str(x)
    return x


def dumps(obj: Any, indent: int | None = None) -> str:
    """Strict JSON text of ``obj`` (see the module docstring)."""
    return json.dumps(plain(obj), indent=indent, allow_nan=False)
