"""YAML scalars as a profile writes them: numbers as they were written (``0.25pi``, ``1500``),
text plain where every YAML reader takes it as that text (else JSON-quoted), vectors in flow
style, and the rows of ``history`` entries — shared by the canonical layout (:mod:`.save`)
and the in-place edit (:mod:`.inplace`), so both write a value the same way."""

from __future__ import annotations

import math
from typing import Any

import yaml

from .model import Expr
from .yamltree import plain_load


def number(value: Any) -> str:
    if isinstance(value, Expr):
        # as it was written: 1500 stays 1500, 0.34pi-0.1 stays an expression
        doc = plain_load(f"k: {value.text}")
        plain = doc.get("k") if isinstance(doc, dict) else None
        if isinstance(plain, (int, float)) and not isinstance(plain, bool) and plain == float(value):
            return value.text
        return scalar(value.text)
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise ValueError(f"cannot write {value!r} into a profile: numbers must be finite")
        if value == int(value) and abs(value) < 1e15:
            return f"{value:.1f}"
        text = repr(value)
        if "e" in text and "." not in text:  # PyYAML reads 1e-05 as text; 1.0e-05 as a float
            mantissa, exp = text.split("e")
            text = f"{mantissa}.0e{exp}"
        return text
    return scalar(value)


def scalar(value: Any) -> str:
    """A YAML scalar that reads back as exactly ``value`` (plain when safe, else JSON-quoted)."""
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return number(value)
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        if value and "\n" not in value and value == value.strip():
            # plain only when every YAML reads it as this text: the profile loader, and a
            # YAML 1.1 one (PyYAML's), which would take 2026-12-14 for a date and yes for true
            if plain_load(f"k: {value}") == {"k": value} and plain_load(f"[{value}]") == [value]:
                try:
                    if yaml.safe_load(f"k: {value}") == {"k": value} and yaml.safe_load(f"[{value}]") == [value]:
                        return value
                except yaml.YAMLError:
                    pass
        return _quote(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(scalar(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{" + ", ".join(f"{scalar(k)}: {scalar(v)}" for k, v in value.items()) + "}"
    raise TypeError(f"cannot write {type(value).__name__} into a profile")


# What YAML lets stand raw in a double-quoted scalar: printable characters, less
# the ones it treats as line breaks (NEL, LS, PS). Everything else is escaped.
def _yaml_printable(ch: str) -> bool:
    c = ord(ch)
    if ch in "\x85\u2028\u2029":
        return False
    return (
        c == 0x09
        or 0x20 <= c <= 0x7E
        or 0xA0 <= c <= 0xD7FF
        or 0xE000 <= c <= 0xFFFD
        or 0x10000 <= c <= 0x10FFFF
    )


def _quote(value: str) -> str:
    """A double-quoted YAML scalar holding exactly ``value``."""
    out = ['"']
    for ch in value:
        if ch == '"':
            out.append('\\"')
        elif ch == "\\":
            out.append("\\\\")
        elif ch == "\n":
            out.append("\\n")
        elif _yaml_printable(ch):
            out.append(ch)
        elif ord(ch) <= 0xFF:
            out.append(f"\\x{ord(ch):02x}")
        elif ord(ch) <= 0xFFFF:
            out.append(f"\\u{ord(ch):04x}")
        else:
            out.append(f"\\U{ord(ch):08x}")
    out.append('"')
    return "".join(out)


def block(key: str, text: str) -> list[str]:
    """``key: |`` with ``text`` as a literal block, if YAML reads it back exactly; else quoted."""
    chomp = "+" if text.endswith("\n\n") else ("" if text.endswith("\n") else "-")
    lines = text[:-1].split("\n") if text.endswith("\n") else text.split("\n")
    if chomp == "+":
        lines = text.split("\n")[:-1]
    indent = "2" if lines and lines[0].startswith(" ") else ""
    rows = [f"{key}: |{indent}{chomp}"] + [("  " + line) if line else "" for line in lines]
    block = "\n".join(rows) + "\n"
    try:
        if plain_load(block) == {key: text} and yaml.safe_load(block) == {key: text}:  # every YAML reads it so
            return rows
    except yaml.YAMLError:
        pass
    return [f"{key}: {_quote(text)}"]


def vector(values) -> str:
    return "[" + ", ".join(number(v) for v in values) + "]"


def history_rows(entries) -> list[str]:
    """The lines of ``history`` entries, as the canonical layout and an in-place save write them."""
    rows = []
    for entry in entries:
        rows.append(f"  - when: {scalar(entry.when)}")
        rows += [f"    {key}: {scalar(getattr(entry, key))}" for key in ("what", "old", "new")]
        if entry.note is not None:
            rows.append(f"    note: {scalar(entry.note)}")
    return rows
