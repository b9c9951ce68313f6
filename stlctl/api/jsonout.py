"""Strict JSON for everything stlctl prints or writes with ``--json``.

Python's ``json`` writes ``NaN``, ``Infinity`` and ``-Infinity`` for non-finite floats, which no
JSON parser has to accept (``jq``, JavaScript, Go all reject them). stlctl's rule: a non-finite
number is written as ``null`` (a robustness that overflowed, a filter margin of an inactive row,
a spread that could not be computed), and the text is produced with ``allow_nan=False`` so that
nothing else can slip through. numpy scalars and arrays become numbers and lists, paths strings.
The same functions (:func:`stlctl.atomic.strict_json`) write the run directory's JSON files and
``metrics.jsonl``.

>>> import numpy as np
>>> dumps({"rho": float("inf"), "ok": np.bool_(True), "x": np.array([1.0, np.nan])})
'{"rho": null, "ok": true, "x": [1.0, null]}'
"""

from __future__ import annotations

from stlctl.atomic import json_plain as plain
from stlctl.atomic import strict_json as dumps

__all__ = ["dumps", "plain"]
