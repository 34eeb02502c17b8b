"""Units at the edges, and the small expression language of profiles and options.

Inside spidercal everything is centimetres and radians. Values written by people
may carry units and small expressions (docs/reference.md#profile-fields)::

    0.34pi-0.1      -(0.34pi-0.005)      45deg      pi/4      20cm      0.2m

The grammar (no ``eval``; a recursive-descent parser over a tokenizer)::

    expr   := term (('+' | '-') term)*
    term   := unary (('*' | '/') unary)*
    unary  := ('+' | '-') unary | atom
    atom   := NUMBER [UNIT] | UNIT | '(' expr ')' [UNIT]

A unit written right after a number or a parenthesis multiplies it (``0.34pi``,
``(1/3)pi``). Every value has a dimension: ``angle`` (pi, rad, deg, °), ``length``
(cm, mm, m) or none. A plain number takes the unit of the field it is written in
(radians for angles, centimetres for lengths); adding an angle to a length, or
writing a length where an angle belongs, is an error.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

ANGLE = "angle"
LENGTH = "length"

# unit -> (factor to the internal unit, dimension)
UNITS: dict[str, tuple[float, str]] = {
    "pi": (math.pi, ANGLE),
    "rad": (1.0, ANGLE),
    "deg": (math.pi / 180.0, ANGLE),
    "°": (math.pi / 180.0, ANGLE),
    "cm": (1.0, LENGTH),
    "mm": (0.1, LENGTH),
    "m": (100.0, LENGTH),
}


def deg(radians: float) -> float:
    """Radians → degrees, for display."""
    return math.degrees(radians)


def no_negative_zero(value: float) -> float:
    """For display: rounding noise around 0 shows as 0.0000, never -0.0000."""
    return 0.0 if abs(value) < 5e-5 else value


class ExpressionError(ValueError):
    """An expression that cannot be evaluated; the message says why."""


@dataclass(frozen=True)
class Quantity:
    value: float
    dimension: str | None


# ASCII digits and spaces only: Python's \d and float() would take '３.22' (full-width) as 3.22
_TOKEN = re.compile(
    r"\s*(?:(?P<number>(?:\d+\.?\d*|\.\d+)(?:[eE][+-]?\d+)?)|(?P<name>[A-Za-z_°µ]+)|(?P<op>[-+*/()]))", re.ASCII
)


def _tokenize(text: str) -> list[tuple[str, str]]:
    tokens: list[tuple[str, str]] = []
    pos = 0
    stripped = text.rstrip()
    while pos < len(stripped):
        m = _TOKEN.match(stripped, pos)
        if not m:
            raise ExpressionError(f"unexpected {stripped[pos:].strip()[:1]!r} in {text!r}")
        kind = m.lastgroup
        assert kind is not None
        tokens.append((kind, m.group(kind)))
        pos = m.end()
    return tokens


MAX_EXPRESSION = 200  # characters
MAX_NESTING = 16  # parentheses and signs within one another


class _Parser:
    def __init__(self, text: str):
        if len(text) > MAX_EXPRESSION:
            raise ExpressionError(f"an expression of {len(text)} characters; at most {MAX_EXPRESSION}")
        self.text = text
        self.tokens = _tokenize(text)
        self.pos = 0
        self.depth = 0

    def _deeper(self) -> None:
        self.depth += 1
        if self.depth > MAX_NESTING:
            raise ExpressionError(f"nested more than {MAX_NESTING} deep in {self.text[:40]!r}…")

    def peek(self) -> tuple[str, str] | None:
        return self.tokens[self.pos] if self.pos < len(self.tokens) else None

    def take(self) -> tuple[str, str]:
        tok = self.peek()
        if tok is None:
            raise ExpressionError(f"{self.text!r} ends too early")
        self.pos += 1
        return tok

    def parse(self) -> Quantity:
        if not self.tokens:
            raise ExpressionError("empty value")
        q = self.expr()
        if self.peek() is not None:
            raise ExpressionError(f"unexpected {self.peek()[1]!r} in {self.text!r}")
        return q

    def expr(self) -> Quantity:
        q = self.term()
        while (tok := self.peek()) is not None and tok[1] in "+-":
            self.take()
            r = self.term()
            q = _add(q, r if tok[1] == "+" else Quantity(-r.value, r.dimension), self.text)
        return q

    def term(self) -> Quantity:
        q = self.unary()
        while (tok := self.peek()) is not None and tok[1] in "*/":
            self.take()
            r = self.unary()
            q = _mul(q, r, self.text) if tok[1] == "*" else _div(q, r, self.text)
        return q

    def unary(self) -> Quantity:
        tok = self.peek()
        if tok is not None and tok[1] in "+-":
            self.take()
            self._deeper()
            q = self.unary()
            self.depth -= 1
            return q if tok[1] == "+" else Quantity(-q.value, q.dimension)
        return self.atom()

    def atom(self) -> Quantity:
        kind, text = self.take()
        if kind == "number":
            q = Quantity(float(text), None)
        elif kind == "name":
            return _unit(text, self.text)
        elif text == "(":
            self._deeper()
            q = self.expr()
            self.depth -= 1
            if self.take()[1] != ")":
                raise ExpressionError(f"missing ')' in {self.text!r}")
        else:
            raise ExpressionError(f"unexpected {text!r} in {self.text!r}")
        nxt = self.peek()
        if nxt is not None and nxt[0] == "name":  # implicit multiplication: 0.34pi, (1/3)pi
            self.take()
            q = _mul(q, _unit(nxt[1], self.text), self.text)
        return q


def _unit(name: str, text: str) -> Quantity:
    if name not in UNITS:
        known = ", ".join(u for u in UNITS if u != "°")
        raise ExpressionError(f"unknown unit {name!r} in {text!r} (known: {known})")
    factor, dim = UNITS[name]
    return Quantity(factor, dim)


def _an(dimension: str) -> str:
    return f"an {dimension}" if dimension[0] in "aeiou" else f"a {dimension}"


def _add(a: Quantity, b: Quantity, text: str) -> Quantity:
    if a.dimension and b.dimension and a.dimension != b.dimension:
        raise ExpressionError(f"cannot add {_an(a.dimension)} and {_an(b.dimension)} in {text!r}")
    return Quantity(a.value + b.value, a.dimension or b.dimension)


def _mul(a: Quantity, b: Quantity, text: str) -> Quantity:
    if a.dimension and b.dimension:
        raise ExpressionError(f"cannot multiply {_an(a.dimension)} by {_an(b.dimension)} in {text!r}")
    return Quantity(a.value * b.value, a.dimension or b.dimension)


def _div(a: Quantity, b: Quantity, text: str) -> Quantity:
    if b.value == 0.0:
        raise ExpressionError(f"division by zero in {text!r}")
    if b.dimension and a.dimension != b.dimension:
        raise ExpressionError(f"cannot divide by {_an(b.dimension)} in {text!r}")
    return Quantity(a.value / b.value, None if b.dimension else a.dimension)


def evaluate(text: str) -> Quantity:
    """Evaluate an expression; raise :class:`ExpressionError` with the reason."""
    q = _Parser(text).parse()
    if not math.isfinite(q.value):
        raise ExpressionError(f"{text!r} is not a finite number")
    return q


def parse_quantity(text: str, dimension: str, default_factor: float = 1.0) -> float:
    """Evaluate ``text`` as a value of ``dimension`` in internal units.

    A plain number (no unit) is multiplied by ``default_factor``: the unit of the
    field or option (``rad(1)`` for an option given in degrees, say).
    """
    q = evaluate(text)
    if q.dimension is None:
        return q.value * default_factor
    if q.dimension != dimension:
        raise ExpressionError(f"{text!r} is {_an(q.dimension)}, expected {_an(dimension)}")
    return q.value


def count(n: int, word: str, plural: str | None = None) -> str:
    """``1 error``, ``2 errors``, ``0 warnings``: a number and its noun, agreeing."""
    return f"{n} {word if n == 1 else (plural or word + 's')}"
