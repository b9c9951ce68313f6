"""Reading spec files and checking the control period: the inputs of the spec language.

A spec file is read as bytes and decoded here, so a binary or Latin-1 file is reported with its
name and the byte offset of the first invalid byte (not as a ``UnicodeDecodeError``), and a huge
file is refused after reading at most :data:`~stlctl.spec.parse.MAX_SPEC_CHARS` x 4 bytes.
"""

from __future__ import annotations

import math
from pathlib import Path

from stlctl.spec.ast import Pos
from stlctl.spec.errors import Source, SpecError
from stlctl.spec.parse import MAX_SPEC_CHARS

MAX_SPEC_BYTES = 4 * MAX_SPEC_CHARS  # UTF-8 needs at most 4 bytes a character


def file_error(name: str | Path, message: str, hint: str = "") -> SpecError:
    """A SpecError about a whole file: ``NAME: error: MESSAGE``."""
    return SpecError(message, hint=hint, source=Source("", str(name)))


def _by_name(path: Path) -> str:
    """A hint for a spec path that does not exist but names a spec found by name (``stlctl specs``)."""
    from stlctl.resources import name_of_missing, spec_index

    name = name_of_missing(path, spec_index())
    return f"a spec named {name!r} exists ({spec_index()[name][1]}): give its name, not a path" if name else ""


def read_spec_text(path: str | Path) -> str:
    """The text of a ``.stl`` file (UTF-8, an optional byte-order mark dropped)."""
    p = Path(path)
    try:
        if p.is_dir():
            raise file_error(p, "is a directory, not a spec file")
        with open(p, "rb") as fh:
            data = fh.read(MAX_SPEC_BYTES + 1)
    except FileNotFoundError:
        raise file_error(p, "no such spec file", _by_name(p)) from None
    except OSError as exc:
        raise file_error(p, f"cannot read the spec: {exc.strerror or exc}") from None
    if len(data) > MAX_SPEC_BYTES:
        raise file_error(p, f"the file is larger than {MAX_SPEC_BYTES // 1024} KiB; stlctl reads specs of at "
                        f"most {MAX_SPEC_CHARS:,} characters")
    try:
        text = data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        raw = exc.object  # the bytes after a byte-order mark: exc.start counts from there
        off = exc.start + len(data) - len(raw)
        raise _at(p, raw.decode("utf-8", "replace"), len(raw[:exc.start].decode("utf-8", "replace")),
                  f"not UTF-8 text (invalid byte 0x{data[off]:02x} at byte offset {off})",
                  "save the spec as UTF-8; is this the right file?") from None
    if "\x00" in text:
        i = text.index(chr(0))
        raise _at(p, text, i, f"contains NUL bytes (at character {i}); this is not a text file")
    return text


def _at(path: Path, text: str, index: int, message: str, hint: str = "") -> SpecError:
    """A SpecError at character ``index`` of ``text``: file:line:col, and its line cut to 200
    characters with control characters shown as U+FFFD (a binary file's bytes must not reach the
    terminal); no line at all when the culprit lies beyond that."""
    start = text.rfind("\n", 0, index) + 1
    line, col = text.count("\n", 0, index) + 1, index - start + 1
    end = text.find("\n", start)
    shown = text[start:end if end >= 0 else len(text)][:200] if col <= 200 else ""
    shown = "".join(c if c.isprintable() or c == "\t" else "\ufffd" for c in shown)
    return SpecError(message, Pos(line, col, line, col + 1), hint, Source("\n" * (line - 1) + shown, str(path)))


def check_dt(dt: float | None, name: str = "<spec>") -> float | None:
    """``dt`` itself if it is None or a positive, finite number of seconds; a SpecError otherwise."""
    if dt is None:
        return None
    try:
        ok = math.isfinite(float(dt)) and float(dt) > 0
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise file_error(name, f"the control period dt must be a positive, finite number of seconds, got {dt!r}",
                         "pass --dt SECONDS, e.g. --dt 0.1, or fix the robot's dt")
    return float(dt)
