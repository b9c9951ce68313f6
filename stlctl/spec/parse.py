"""Parse ``.stl`` text into a typed, position-carrying AST.

The Lark grammar (``grammar.lark``, LALR(1): linear in the text) gives a parse tree;
:class:`~stlctl.spec.builder.Builder` turns it bottom-up into :mod:`stlctl.spec.ast` nodes.
This module is the error boundary of the spec language: whatever goes wrong while reading spec
text leaves it as a located :class:`~stlctl.spec.errors.SpecError`, never as another exception.
Spec text is limited to :data:`MAX_SPEC_CHARS` characters (256 KiB: real specs are a few KB and
the pure-Python parser reads about 100 KB/s on a busy core).
"""

from __future__ import annotations

from functools import lru_cache
from importlib import resources

from lark import Lark, Token
from lark.exceptions import UnexpectedCharacters, UnexpectedEOF, UnexpectedInput, UnexpectedToken, VisitError

from stlctl.spec.ast import Pos
from stlctl.spec.builder import Builder, ParsedSpec, fmt_dt
from stlctl.spec.errors import ShapeError, Source, SpecError, SpecSyntaxError, normalize_newlines
from stlctl.spec.terms import mpos, tpos

__all__ = ["MAX_SPEC_CHARS", "ParsedSpec", "end_pos", "fmt_dt", "parse_text"]

MAX_SPEC_CHARS = 256 * 1024
KEYWORDS = ("_AND", "_OR", "IMPLIES", "NOT", "IN", "UNTIL", "EVENTUALLY", "ALWAYS", "TRUE", "FALSE")
LOOKALIKES = {"≥": "'>='", "≤": "'<='", "−": "'-'", "–": "'-'", "×": "'*'", "·": "'*'", "÷": "'/'", "∧": "'and'",
              "∨": "'or'", "¬": "'not'", "→": "'->'", "⇒": "'->'", "□": "'G'", "◇": "'F'", "◊": "'F'", "∈": "'in'",
              "∉": "'not in'", "~": "'not'", "°": "'deg' (45deg)", "\xa0": "use a plain space", "\u200b": "delete it",
              "\u2028": "use a plain line end"}
_IFF = "(a -> b) and (b -> a) for 'a iff b'"
MISSING_OPERATORS = {"<->": _IFF, "<=>": _IFF, "iff": _IFF, "xor": "(a or b) and not (a and b) for 'a xor b'"}
# Units written another way, and what stlctl calls them; other units that have no stlctl spelling.
UNIT_SPELLINGS = {"sec": "s", "secs": "s", "second": "s", "seconds": "s", "msec": "ms", "msecs": "ms",
                  "millisecond": "ms", "milliseconds": "ms", "degree": "deg", "degrees": "deg", "radian": "rad",
                  "radians": "rad"}
OTHER_UNITS = ("min", "mins", "minute", "minutes", "h", "hr", "hour", "hours", "us", "ns", "m", "cm", "mm", "km",
               "kg", "n", "nm", "rpm", "hz", "mps")
LOWER_KEYWORDS = ("and", "or", "not", "in", "implies", "until", "eventually", "always", "true", "false")
_UPPER = "F, G and U are upper case: write F[a, b] phi, G[a, b] phi, phi U[a, b] psi"
_PAST = "stlctl has only future-time operators: state the property forward from t = 0 with F, G and U"
_NEXT = ("next", "write F[1, 1] phi for 'phi at the next step'")
_EDGE = ("an edge", "write (x < c) and F[1, 1] (x >= c) for 'x rises through c'")
# Operators of other STL tools (rtamt, Breach, textbooks) that stlctl lacks: (what it is, what to write).
# Only consulted for text that failed to parse, so a signal named X or H is still a signal.
FOREIGN_OPERATORS = {
    "X": _NEXT, "next": _NEXT, "H": ("historically", _PAST), "historically": ("historically", _PAST),
    "O": ("once", _PAST), "once": ("once", _PAST), "P": ("previous", _PAST), "Y": ("previous", _PAST),
    "prev": ("previous", _PAST), "S": ("since", _PAST), "since": ("since", _PAST),
    "R": ("release", "write not (not a U[s, t] not b) for a R[s, t] b"),
    "release": ("release", "write not (not a U[s, t] not b) for a R[s, t] b"),
    "W": ("weak until", "write (a U[s, t] b) or G[0, t] a for a W[s, t] b"),
    "rise": _EDGE, "fall": _EDGE, "alw_": ("Breach's always", "write G[a, b] phi"),
    "ev_": ("Breach's eventually", "write F[a, b] phi"), "f": ("f", _UPPER), "g": ("g", _UPPER), "u": ("u", _UPPER),
}

TOKEN_NAMES = {
    "RBRACK": "']'", "LBRACK": "'['", "RPAR": "')'", "LPAR": "'('", "COMMA": "','", "COLON": "':'",
    "NAME": "a name", "NUMBER": "a number", "UNIT": "a unit (s, ms, deg)", "CMP": "a comparison (>= > <= <)",
    "_AND": "'and'", "_OR": "'or'", "IMPLIES": "'->'", "NOT": "'not'", "IN": "'in'", "UNTIL": "'U'",
    "EVENTUALLY": "'F'", "ALWAYS": "'G'", "ADDOP": "'+' or '-'", "MULOP": "'*' or '/'", "POW": "'^'",
    "EQUAL": "'='", "MINUS": "'-'", "PLUS": "'+'", "DOT": "'.'", "TRUE": "'true'", "FALSE": "'false'",
    "CONST": "'const'", "REGION": "'region'", "LET": "'let'", "TASK": "'task'", "SAFETY": "'safety'",
    "$END": "the end of the file",
}


@lru_cache(maxsize=1)
def _lark() -> Lark:
    grammar = resources.files("stlctl.spec").joinpath("grammar.lark").read_text()
    return Lark(grammar, parser="lalr", lexer="contextual", propagate_positions=True, maybe_placeholders=False,
                cache=True)  # the LALR tables, cached in the temp dir


def parse_text(text: str, name: str = "<spec>", signals: dict[str, int] | None = None,
               dt: float | None = None, signal_origin: str = "the robot's signals") -> ParsedSpec:
    """Parse spec text. ``signals`` maps signal names to dimensions (None: any free name is a scalar).

    ``signal_origin`` names where the signals come from, for the hint of an unknown name.
    """
    text = normalize_newlines(text)  # a file with CR-only line ends has lines too
    source = Source(text, name)
    if len(text) > MAX_SPEC_CHARS:
        raise SpecError(f"the spec is {len(text):,} characters long; stlctl reads specs of at most "
                        f"{MAX_SPEC_CHARS:,}", Pos(), "a spec this long is almost certainly generated by "
                        "mistake; name repeated parts with 'let'").with_source(source)
    builder = Builder(signals, dt, signal_origin)
    try:
        tree = _lark().parse(text)
        return builder.transform(tree)
    except VisitError as exc:
        orig = exc.orig_exc
        free = sorted(builder.out.free_signals)
        if isinstance(orig, ShapeError) and signals is None and free and not orig.hint:
            # `p - [1, 1]` with no robot: p is a scalar only because nothing said otherwise
            orig.hint = (f"without a robot every free name is a scalar signal (here: {', '.join(free)}); give a "
                         f"robot (--robot NAME) or the sizes (load_spec(..., signals={{{free[0]!r}: 2}}))")
        if isinstance(orig, SpecError):
            raise orig.with_source(source) from None
        pos = mpos(getattr(exc.obj, "meta", None))
        raise SpecError(f"cannot evaluate this part of the spec ({type(orig).__name__}: {orig})", pos
                        ).with_source(source) from None
    except UnexpectedInput as exc:
        raise _syntax_error(exc, text).with_source(source) from None
    except RecursionError:  # defensive: the parser and builder are iterative
        raise SpecError("the spec nests too deeply to read", Pos()).with_source(source) from None


def end_pos(text: str) -> Pos:
    """Just after the last code on the last line that has any (comments are not code)."""
    lines = [line.split("#", 1)[0].rstrip() for line in text.split("\n")]
    n = max((i for i, line in enumerate(lines, 1) if line), default=1)
    end = len(lines[n - 1]) + 1
    return Pos(n, end, n, end + 1)


def _syntax_error(exc: UnexpectedInput, text: str) -> SpecError:
    if isinstance(exc, UnexpectedCharacters):
        pos = Pos(exc.line, exc.column, exc.line, exc.column + 1)
        char = exc.char
        hint = "check for a typo or a missing operator"
        if char in LOOKALIKES:  # pasted from a paper or a word processor
            hint = f"write {LOOKALIKES[char]} for {char}" if char.isprintable() and not char.isspace() else \
                f"{LOOKALIKES[char]} (an invisible character, likely pasted)"
        elif char.isalpha():
            hint = "names are ASCII letters, digits and '_'"
        elif char == ";":
            hint = "a statement needs no ';': the next one starts with const, region, let, task or safety"
        return SpecSyntaxError(f"unexpected character {char!r}", pos, hint)
    if isinstance(exc, UnexpectedEOF):
        return SpecSyntaxError("the file ends in the middle of a statement", end_pos(text))
    assert isinstance(exc, UnexpectedToken)
    tok = exc.token
    expected = sorted(exc.expected)
    shown = [TOKEN_NAMES.get(t, t.lower()) for t in expected if not t.startswith("__")]
    hint = "expected " + ", ".join(dict.fromkeys(shown)) if shown else ""
    if tok.type == "$END":
        return SpecSyntaxError("the file ends in the middle of a statement", end_pos(text), hint)
    prev = _previous_token(exc)
    if "LBRACK" in expected and prev is not None and prev.type in ("EVENTUALLY", "ALWAYS", "UNTIL"):
        return SpecSyntaxError(f"'{prev}' needs a time interval", tpos(prev),
                               f"write {prev}[a, b] with bounds in steps or seconds, e.g. {prev}[0, 2.5s]")
    pos = tpos(tok)
    if pos.end_col <= pos.col:
        pos = Pos(pos.line, pos.col, pos.line, pos.col + max(1, len(str(tok))))
    if tok.type == "EQUAL" and "CMP" in expected:
        return SpecSyntaxError("'=' is not a comparison", pos, "use >=, <=, > or <")
    if tok.type in KEYWORDS and "NAME" in expected:  # e.g. a CSV column or a const named 'U' or 'in'
        hint += f"; {str(tok)!r} is a keyword, never a name"
    word = text[tok.start_pos:tok.start_pos + 3] if tok.type == "CMP" and tok.start_pos is not None else str(tok)
    if word in MISSING_OPERATORS:  # operators of other STL tools, which stlctl spells out
        wide = Pos(pos.line, pos.col, pos.line, pos.col + len(word))
        return SpecSyntaxError(f"stlctl has no {word!r} operator", wide, f"write {MISSING_OPERATORS[word]}")
    foreign = _misspelt(tok, text, expected, pos) or _foreign_operator(tok, text, pos)
    if foreign is not None:
        return foreign
    habit = _other_language(tok, text, expected, pos) or _after_number(tok, prev, text, pos)
    if habit is not None:
        return habit
    stack = getattr(getattr(exc, "state", None), "value_stack", None) or []
    if tok.type == "CMP" and len(stack) >= 2 and getattr(stack[-2], "type", "") == "CMP":  # `0 <= x` then `<=`
        return SpecSyntaxError(f"unexpected {str(tok)!r}: comparisons do not chain", pos,
                               "write 0 <= x and x <= 1, or x in box([0], [1])")
    return SpecSyntaxError(f"unexpected {str(tok)!r}", pos, hint)


def _next_char(tok: Token, text: str) -> str:
    """The first character of code after a token ('' at the end)."""
    return text[tok.end_pos:].lstrip()[:1] if tok.end_pos is not None else ""


def _misspelt(tok: Token, text: str, expected: list[str], pos: Pos) -> SpecError | None:
    """A keyword in capitals (``AND``), ``notin``, or two formulas with no operator between them."""
    word = str(tok)
    if tok.type == "NAME" and _next_char(tok, text) == "=":
        return None  # `AND = 1`: a statement without its keyword (_other_language says so)
    if tok.type == "NAME" and word.lower() in LOWER_KEYWORDS:
        return SpecSyntaxError(f"unexpected {word!r}: keywords are lower case", pos, f"write {word.lower()!r}")
    if tok.type == "NAME" and word.lower() in ("notin", "outside"):
        return SpecSyntaxError(f"unexpected {word!r}", pos, "write 'not in' (p not in obstacle)")
    if tok.type in ("EVENTUALLY", "ALWAYS", "NOT", "TRUE", "FALSE", "LPAR") and "_AND" in expected:
        return SpecSyntaxError(f"unexpected {word!r}: two formulas need an operator between them",
                               pos, "join two formulas with 'and', 'or' or '->'")
    return None


def _after_number(tok: Token, prev: Token | None, text: str, pos: Pos) -> SpecError | None:
    """A name right after a number: a unit stlctl does not know (``2sec``, ``5 min``, ``2m``) or a
    product without its ``*`` (``2 x``)."""
    if tok.type != "NAME" or prev is None or prev.type != "NUMBER" or prev.end_pos is None:
        return None
    word, gap = str(tok), text[prev.end_pos:tok.start_pos]
    if "\n" in gap:  # the next statement without its keyword: _other_language's case, or another typo
        return None
    if word in UNIT_SPELLINGS:
        return SpecSyntaxError(f"unknown unit {word!r}", pos, f"write {prev}{UNIT_SPELLINGS[word]}")
    if word.lower() in OTHER_UNITS or not gap:
        return SpecSyntaxError(f"unknown unit {word!r}", pos, "the units are s and ms (durations), deg and rad "
                               "(angles); everything else is a plain number in SI units (metres, m/s, radians)")
    return SpecSyntaxError(f"unexpected {word!r} after the number {prev}", pos, f"write {prev} * {word} for a product")


def _foreign_operator(tok: Token, text: str, pos: Pos) -> SpecError | None:
    """An operator of another STL tool: infix (``a R[0, 3] b``, the culprit itself) or prefix
    (``H[0, 3] phi``, ``next (phi)``: the name before the innermost bracket still open at the culprit,
    which the parser took for an index or a function call)."""
    at = tok.start_pos if tok.start_pos is not None else -1
    after = _next_char(tok, text)
    if tok.type == "NAME" and str(tok) in FOREIGN_OPERATORS:
        if after not in ("[", "(") and (len(tok) == 1 or after == "="):
            return None  # `R = 0.5`: a statement without its keyword (_other_language says so)
        word, where = str(tok), Pos(pos.line, pos.col, pos.line, pos.col + len(str(tok)))  # `a R[0, 3] b`
    else:
        depth, i = 0, at - 1
        while i >= max(0, at - 4000) and not (depth == 0 and text[i] in "(["):
            depth += {")": 1, "]": 1, "(": -1, "[": -1}.get(text[i], 0)
            i -= 1
        head = text[:i].rstrip() if i >= 0 else ""
        j = len(head)
        while j > 0 and (head[j - 1].isalnum() or head[j - 1] == "_") and head[j - 1].isascii():
            j -= 1
        word = head[j:]
        if word not in FOREIGN_OPERATORS:
            return None
        line = text.count("\n", 0, j) + 1
        col = j - text.rfind("\n", 0, j)
        where = Pos(line, col, line, col + len(word))
    what, hint = FOREIGN_OPERATORS[word]
    named = f" ({what})" if what != word else ""
    return SpecSyntaxError(f"stlctl has no {word!r} operator{named}", where, hint)


def _other_language(tok: Token, text: str, expected: list[str], pos: Pos) -> SpecError | None:
    """Habits from C, Python or other STL tools: ``!=``, ``//`` comments, ``phi = ...`` statements."""
    at = tok.start_pos if tok.start_pos is not None else -1
    if tok.type == "EQUAL" and at > 0 and text[at - 1] == "!":
        return SpecSyntaxError("'!=' is not a comparison", Pos(pos.line, pos.col - 1, pos.line, pos.col + 1),
                               "write x < 1 or x > 1; a robustness needs >=, <=, > or <")
    for start in (at, at - 1):  # the parser stops at the first '/' of '//' or at the second
        if str(tok) in "/*" and start >= 0 and text[start:start + 2] in ("//", "/*"):
            where = Pos(pos.line, pos.col - (at - start), pos.line, pos.col - (at - start) + 2)
            return SpecSyntaxError(f"unexpected {text[start:start + 2]!r}", where,
                                   "comments start with '#' and end with the line")
    line_start = text.rfind("\n", 0, max(at, 0)) + 1
    if tok.type == "NAME" and not text[line_start:at].strip() and text[tok.end_pos:].lstrip().startswith("="):
        return SpecSyntaxError(f"unexpected {str(tok)!r}: a statement starts with const, region, let, task or "
                               "safety", pos, f"name a formula with 'let {tok} = ...', then write 'task = {tok}'")
    return None


def _previous_token(exc: UnexpectedToken) -> Token | None:
    hist = getattr(exc, "token_history", None)
    if hist:
        return hist[-1]
    return None
