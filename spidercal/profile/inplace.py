"""Saving a profile by editing the user's file in place: comments, order, blank lines and
expressions stay as they were written; only the values recorded change, and the history
grows.

The loader knows where every value sits (:func:`~.yamltree.load_tree` with ``spans``). A
save compares the profile as it was read with the profile as it is now, field by field,
and turns each difference into an edit of the text:

- a value that changed: its span replaced (``assembly_offset: 0.02  # my note`` →
  ``assembly_offset: 0.0311  # my note``);
- a limit that became explicit: a new line after the joint's last key, at its indentation;
- a limit that became implicit again: its line removed;
- new history entries: appended to ``history`` (``history: []`` becomes a block).

Anything else that differs (a section the file does not have, a geometry change, a joint
written in flow style) returns None, and the caller writes the canonical layout instead.
The caller always reads the result back and compares it with the profile: an edit that
would not mean exactly the profile is never written.
"""

from __future__ import annotations

from typing import Any

from .model import Profile
from .scalars import history_rows, number, scalar
from .yamltree import load_tree

JOINT_KEYS = ("channel", "offset", "direction", "assembly_offset", "negative_limit", "positive_limit")


def _same(a: Any, b: Any) -> bool:
    """Equal, and written the same where either remembers its text (an expression)."""
    if a is None or b is None:
        return a is b
    if getattr(a, "text", None) != getattr(b, "text", None) and (hasattr(a, "text") and hasattr(b, "text")):
        return False
    return a == b


def edit_in_place(text: str, filename: str, old: Profile, new: Profile) -> str | None:
    """``text`` (the file ``old`` was read from) edited to hold ``new``; None when the
    difference is not one this can make in place."""
    spans: dict = {}
    data, lines, problems = load_tree(text, filename, spans=spans)
    if data is None or problems:
        return None
    # only what records change may differ; anything else: the canonical layout
    if (old.version, old.description, old.servo, old.controller, old.body, old.gait) != \
            (new.version, new.description, new.servo, new.controller, new.body, new.gait):
        return None
    if set(old.legs) != set(new.legs):
        return None
    edits: list[tuple[int, int, str]] = []  # (start, end, replacement) in text
    # new lines end as the file's lines do (a CRLF file stays CRLF): its first line break says
    first_break = text.find("\n")
    newline = "\r\n" if first_break > 0 and text[first_break - 1] == "\r" else "\n"
    if old.name != new.name:
        span = spans.get(("name",))
        if span is None:
            return None
        edits.append((span[0], span[1], scalar(new.name)))
    for leg, lo in old.legs.items():
        ln = new.legs[leg]
        if (lo.mount, lo.d1, lo.d2, lo.d3, lo.d3x, lo.masses) != (ln.mount, ln.d1, ln.d2, ln.d3, ln.d3x, ln.masses):
            return None
        if len(lo.joints) != len(ln.joints):
            return None
        for i, (jo, jn) in enumerate(zip(lo.joints, ln.joints)):
            if jo.servo != jn.servo:
                return None
            for key in JOINT_KEYS:
                before, after = getattr(jo, key), getattr(jn, key)
                if _same(before, after):
                    continue
                edit = _joint_edit(text, spans, ("legs", leg, "joints", i), key, after, newline)
                if edit is None:
                    return None
                edits.append(edit)
    history = _history_edit(text, spans, old, new, newline)
    if history is None:
        return None
    edits.extend(history)
    out = text
    for start, end, replacement in sorted(edits, key=lambda e: (e[0], e[1]), reverse=True):
        out = out[:start] + replacement + out[end:]
    return out


def _keep_comment_column(text: str, start: int, end: int, replacement: str) -> tuple[int, int, str]:
    """Replace ``text[start:end]``; a comment after it on the line stays in its column (the
    spaces before it give or take, keeping at least one)."""
    gap_end = end
    while gap_end < len(text) and text[gap_end] == " ":
        gap_end += 1
    if gap_end < len(text) and text[gap_end] == "#" and gap_end > end:
        room = (gap_end - start) - len(replacement)
        return (start, gap_end, replacement + " " * max(1, room))
    return (start, end, replacement)


def _line_end(text: str, index: int) -> int:
    """Index just past the newline of the line holding ``index`` (or the text's end)."""
    nl = text.find("\n", index)
    return len(text) if nl < 0 else nl + 1


def _line_start(text: str, index: int) -> int:
    return text.rfind("\n", 0, index) + 1


def _joint_edit(text: str, spans: dict, joint: tuple, key: str, value: Any,
                newline: str = "\n") -> tuple[int, int, str] | None:
    path = joint + (key,)
    if path in spans:
        start, end, key_start, key_column = spans[path]
        if value is None:  # back to the default: the key's line goes, if it holds nothing else
            line_start = _line_start(text, key_start)
            if text[line_start:key_start].strip():
                return None  # e.g. "- negative_limit: ..." opens the item: not removable alone
            return (line_start, _line_end(text, end), "")
        return _keep_comment_column(text, start, end, number(value) if key not in ("channel", "direction") else str(value))
    if value is None:
        return None  # absent and still absent: no difference (cannot happen)
    # a new key: after the joint's last key, at the same indentation
    siblings = [spans[p] for p in spans if len(p) == len(joint) + 1 and p[: len(joint)] == joint]
    if not siblings:
        return None
    last = max(siblings, key=lambda s: s[1])
    column = max(s[3] for s in siblings)  # the item's keys' column ("- channel" sits further left)
    at = _line_end(text, last[1])
    if at == len(text) and not text.endswith("\n"):
        return None
    rendered = number(value) if key not in ("channel", "direction") else str(value)
    return (at, at, " " * column + f"{key}: {rendered}{newline}")


def _history_edit(text: str, spans: dict, old: Profile, new: Profile,
                  newline: str = "\n") -> list[tuple[int, int, str]] | None:
    n = len(old.history)
    if new.history[:n] != old.history:
        return None  # history rewritten (an undo that reached into saved entries): canonical
    added = new.history[n:]
    if not added:
        return []
    rows = ("\n".join(history_rows(added)) + "\n").replace("\n", newline)
    if ("history",) not in spans:
        return None
    start, end, key_start, _ = spans[("history",)]
    if n == 0:
        value = text[start:end]
        if value.strip() not in ("[]", ""):
            return None
        # history: [] → history: (the comment stays) with the block after its line
        line_end = _line_end(text, end)
        if line_end == len(text) and not text.endswith("\n"):
            return None
        # "history: []  # …" loses "[]" only (spaces in its place: the comment stays put)
        edits = [(line_end, line_end, rows)]
        if value.strip() == "[]":
            edits.append((start, end, " " * (end - start) if text[end:line_end].strip().startswith("#") else ""))
        return edits
    # after the last entry: the end of the line holding its last value
    last = max((s[1] for p, s in spans.items() if len(p) >= 2 and p[0] == "history" and p[1] == n - 1), default=None)
    if last is None:
        return None
    at = _line_end(text, last)
    if at == len(text) and not text.endswith("\n"):
        return None
    return [(at, at, rows)]
