"""Spec errors that point at the source: ``file:line:col``, the line, a caret, and a hint.

Each common mistake has its own class so tests (and users catching them) can tell them apart;
all derive from :class:`SpecError`, which the CLI prints without a traceback.
"""

from __future__ import annotations

from dataclasses import dataclass

from stlctl.errors import UserError
from stlctl.spec.ast import NOPOS, Pos


def normalize_newlines(text: str) -> str:
    """CRLF and a lone CR (old Mac files) -> LF. The parser counts lines by LF alone, so the lines a
    caret is drawn under must be cut the same way (``str.splitlines`` also cuts at form feeds,
    U+2028 and others, which may sit in a comment)."""
    return text.replace("\r\n", "\n").replace("\r", "\n")


@dataclass
class Source:
    """The text of a spec and the name to show for it."""

    text: str
    name: str = "<spec>"

    def line(self, n: int) -> str:
        lines = normalize_newlines(self.text).split("\n")
        return lines[n - 1] if 1 <= n <= len(lines) else ""


SHOWN_CHARS = 120  # of a longer line, an error shows this many characters around its culprit


class SpecError(UserError):
    """An error in a ``.stl`` spec, with its location."""

    kind = "error"

    def __init__(self, message: str, pos: Pos = NOPOS, hint: str = "", source: Source | None = None) -> None:
        super().__init__(message)
        self.message, self.pos, self.hint, self.source = message, pos, hint, source

    def with_source(self, source: Source) -> SpecError:
        if self.source is None:
            self.source = source
        return self

    @property
    def location(self) -> str:
        name = self.source.name if self.source else "<spec>"
        return f"{name}:{self.pos.line}:{self.pos.col}" if self.pos.line else name

    def render(self) -> str:
        """The one-screen message: location, the line with a caret under the culprit, a hint."""
        out = [f"{self.location}: error: {self.message}"]
        text = self.source.line(self.pos.line) if self.source is not None and self.pos.line else ""
        if text:  # nothing to point at on an empty (or withheld) line
            num = str(self.pos.line)
            width = 1
            if self.pos.end_line == self.pos.line and self.pos.end_col > self.pos.col:
                width = self.pos.end_col - self.pos.col
            col = self.pos.col
            if len(text) > SHOWN_CHARS:  # a generated one-line spec: show the part around the culprit
                start = max(0, min(col - 1 - SHOWN_CHARS // 3, len(text) - SHOWN_CHARS))
                end = start + SHOWN_CHARS
                text = ("..." if start else "") + text[start:end] + ("..." if end < len(text) else "")
                col = col - start + (3 if start else 0)
            width = max(1, min(width, len(text) - col + 1))
            pad = " " * len(num)
            # keep the line's tabs in the caret's indent, so the caret lines up at any tab width
            indent = "".join("\t" if ch == "\t" else " " for ch in text[: col - 1])
            out += [f"{pad} |", f"{num} | {text}", f"{pad} | " + indent + "^" * width]
        if self.hint:
            out.append(f"  = help: {self.hint}")
        return "\n".join(out)

    def __str__(self) -> str:
        return self.render()


class SpecSyntaxError(SpecError):
    kind = "syntax error"


class UnknownNameError(SpecError):
    kind = "unknown name"


class RedefinitionError(SpecError):
    kind = "redefinition"


class IntervalError(SpecError):
    kind = "bad interval"


class UnitError(SpecError):
    kind = "bad unit"


class NeedsDtError(UnitError):
    """An interval in seconds where no dt is known (a CSV's uneven time column may be the reason)."""


class ShapeError(SpecError):
    kind = "shape mismatch"


class TypeMismatchError(SpecError):
    kind = "type error"


class SafetyClassError(SpecError):
    kind = "unsupported safety constraint"


class HorizonTooLongError(SpecError):
    kind = "horizon too long"
