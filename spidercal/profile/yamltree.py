"""Read YAML into plain Python values plus a table of line numbers.

PyYAML's ``safe_load`` keeps the last of two equal keys without a word, and
forgets where each value came from. Here the document is *composed* by a
profile loader, then walked by hand: equal keys in one mapping are reported,
and every value's line is kept in a table keyed by its path, e.g.
``("legs", "RF", "joints", 1, "offset")``.

A profile is data a robot's safety rests on, so the loader reads a small, plain
YAML and cannot be crashed or exhausted by a file:

- **YAML 1.2 core-schema scalars, decimal only**: ``true``/``false``, ``null``/``~``,
  integers like ``1500`` and ``-3``, floats like ``0.5`` and ``1e-3``. No YAML 1.1
  forms: ``25:00`` (base 60), ``0x1F``, ``0o17``, ``yes``/``on``, ``2022-02-30``
  (dates) are plain text, which the field then refuses with its line;
- **no anchors, aliases or tags** (``&a``, ``*a``, ``!!int``): each is a problem
  with its line, nothing is expanded (no alias bombs);
- **bounds**: at most ``MAX_BYTES`` bytes of text (UTF-8, not characters), ``MAX_DEPTH`` levels of nesting,
  ``MAX_NODES`` values, numbers of at most ``MAX_DIGITS`` digits.
"""

from __future__ import annotations

import re
from typing import Any

import yaml

from ..errors import Problem

MAX_BYTES = 1_000_000  # a profile with years of history is ~50 kB


def read_existing(path, nothing: str) -> bytes | None:
    """A profile file's bytes as a save or a restore reads it under the lock (None: there is no
    file): within the bound and only from a regular file — a FIFO or a device put there is
    refused (:class:`~spidercal.errors.BadInput` ending in ``nothing``), never waited on."""
    from ..errors import BadInput
    from ..untrusted import NotRead, read_regular

    try:
        return read_regular(path, MAX_BYTES)
    except NotRead as exc:
        if exc.kind == "missing":
            return None
        raise BadInput(f"{path}: {exc.reason}; {nothing}") from None
MAX_DEPTH = 24  # the deepest a profile goes is 6 (legs.RF.joints[0].servo...)
MAX_NODES = 200_000  # values in one file (10 000 history entries are ~60 000)
MAX_DIGITS = 30  # digits in one number


class _TooBig(yaml.YAMLError):
    """The file passes a bound: one problem at the node where it did."""

    def __init__(self, line: int, message: str):
        super().__init__(message)
        self.line, self.message = line, message


class WrittenFloat(float):
    """A float that remembers its text (``2e-4``), so that a save can write it back as written."""

    def __new__(cls, value: float, text: str):
        obj = super().__new__(cls, value)
        obj.text = text
        return obj


def plain_load(text: str) -> Any:
    """``text`` as the profile loader reads it; ``REJECTED`` if it refuses it (an anchor, a
    tag, bad syntax): what a save uses to decide whether a scalar can stand unquoted."""
    try:
        loader = ProfileLoader(text)
        try:
            data = loader.get_single_data()
            return REJECTED if loader.refusals else data
        finally:
            loader.dispose()
    except yaml.YAMLError:
        return REJECTED


# libyaml's C parser gives the events ten times faster than PyYAML's Python scanner (a 1 MB
# file in well under 2 s); the composing, with every check below, stays in Python.
if getattr(yaml, "__with_libyaml__", False):
    from yaml._yaml import CParser as _Events
else:  # pragma: no cover - PyYAML built without libyaml
    class _Events(yaml.reader.Reader, yaml.scanner.Scanner, yaml.parser.Parser):
        def __init__(self, stream):
            yaml.reader.Reader.__init__(self, stream)
            yaml.scanner.Scanner.__init__(self)
            yaml.parser.Parser.__init__(self)


class ProfileLoader(yaml.composer.Composer, _Events, yaml.constructor.SafeConstructor, yaml.resolver.Resolver):
    """A safe loader with YAML 1.2 core-schema decimal scalars, no anchors/aliases/tags, and bounds."""

    yaml_implicit_resolvers: dict = {}

    def __init__(self, stream):
        _Events.__init__(self, stream)
        yaml.composer.Composer.__init__(self)
        yaml.constructor.SafeConstructor.__init__(self)
        yaml.resolver.Resolver.__init__(self)
        self.refusals: list[tuple[int, str]] = []  # (line, what) for anchors, aliases, tags
        self.refused: dict[tuple[int, int], str] = {}  # the same by (line, column), for their key paths
        self._depth = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        event = self.peek_event()
        line = event.start_mark.line + 1
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise _TooBig(line, f"more than {MAX_NODES} values in one file; a profile is far smaller")
        where = (event.start_mark.line, event.start_mark.column)
        if isinstance(event, yaml.AliasEvent):
            self.get_event()
            self._refuse(line, where, f"the alias *{event.anchor} is not allowed in a profile (write the value out)")
            return yaml.ScalarNode("tag:yaml.org,2002:null", "", event.start_mark, event.end_mark)
        anchor = getattr(event, "anchor", None)
        if anchor is not None:
            self._refuse(line, where, f"the anchor &{anchor} is not allowed in a profile")
            event.anchor = None  # composed as a plain value: nothing can refer to it
        tag = getattr(event, "tag", None)
        if tag is not None:  # any tag, the non-specific ``!`` too (it makes ``! 3`` text)
            shown = "!!" + tag[len("tag:yaml.org,2002:"):] if tag.startswith("tag:yaml.org,2002:") else tag
            self._refuse(line, where, f"the tag {shown} is not allowed in a profile (write the plain value)")
            event.tag = None
            if isinstance(event, yaml.ScalarEvent):
                event.implicit = (True, True)
        self._depth += 1
        if self._depth > MAX_DEPTH:
            raise _TooBig(line, f"nested more than {MAX_DEPTH} levels deep; a profile goes 6 deep")
        try:
            return super().compose_node(parent, index)
        finally:
            self._depth -= 1

    def _refuse(self, line: int, where: tuple[int, int], message: str) -> None:
        self.refusals.append((line, message))
        self.refused[where] = (self.refused[where] + "; " + message) if where in self.refused else message

    def construct_yaml_int(self, node):
        value = self.construct_scalar(node)
        digits = sum(ch.isdigit() for ch in value)
        if digits > MAX_DIGITS:
            raise _TooBig(node.start_mark.line + 1, f"a number of {digits} digits; numbers in a profile have at most {MAX_DIGITS}")
        return int(value.replace("_", ""))

    def construct_yaml_float(self, node):
        value = self.construct_scalar(node)
        if sum(ch.isdigit() for ch in value) > MAX_DIGITS:
            raise _TooBig(node.start_mark.line + 1, f"a number with more than {MAX_DIGITS} digits")
        lower = value.lower()
        if lower in (".inf", "+.inf"):
            return float("inf")
        if lower == "-.inf":
            return float("-inf")
        if lower == ".nan":
            return float("nan")
        return WrittenFloat(float(value), value)


ProfileLoader.add_constructor("tag:yaml.org,2002:int", ProfileLoader.construct_yaml_int)
ProfileLoader.add_constructor("tag:yaml.org,2002:float", ProfileLoader.construct_yaml_float)
# YAML 1.2 core schema, decimal numbers only
ProfileLoader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF"))
ProfileLoader.add_implicit_resolver(
    "tag:yaml.org,2002:null", re.compile(r"^(?:~|null|Null|NULL|)$"), ["~", "n", "N", ""])
ProfileLoader.add_implicit_resolver(
    "tag:yaml.org,2002:int", re.compile(r"^[-+]?[0-9]+$"), list("-+0123456789"))
ProfileLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^(?:[-+]?(?:\.[0-9]+|[0-9]+(?:\.[0-9]*)?)(?:[eE][-+]?[0-9]+)?|[-+]?\.(?:inf|Inf|INF)|\.(?:nan|NaN|NAN))$"),
    list("-+.0123456789"))

#: a key path in the YAML tree: ("legs", "RF", "joints", 1, "offset")
KeyPath = tuple[Any, ...]


def format_path(path: KeyPath) -> str:
    """``("legs", "RF", "joints", 1, "offset")`` → ``legs.RF.joints[1].offset``."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text


class ScalarKey:
    """A mapping key that is not text (``true``, ``1``, ``null``, ``0.5``), told apart by its
    kind as YAML does: to Python ``true`` and ``1`` are one key (``True == 1``), in YAML they
    are two. Shown as the file wrote it (``null``, never ``None``); never equal to a field's
    name (no profile key is anything but text)."""

    __slots__ = ("kind", "value", "text")

    def __init__(self, value: Any):
        if value is None:
            self.kind, self.text = "null", "null"
        elif isinstance(value, bool):
            self.kind, self.text = "bool", "true" if value else "false"
        elif isinstance(value, int):
            self.kind, self.text = "int", str(value)
        else:
            self.kind, self.text = type(value).__name__, getattr(value, "text", None) or repr(value)
            value = float(value) if isinstance(value, float) else value
        self.value = value

    def __eq__(self, other: object) -> bool:
        return isinstance(other, ScalarKey) and (self.kind, self.value) == (other.kind, other.value)

    def __hash__(self) -> int:
        return hash((self.kind, self.value))

    def __str__(self) -> str:
        return self.text

    __repr__ = __str__


def _key(loader, key_node) -> Any:
    """The key of a mapping entry: text as it is, any other scalar as a :class:`ScalarKey`."""
    key = loader.construct_object(key_node, deep=True)
    if isinstance(key, (str, list, dict)):
        return key  # (a list or a mapping as a key is refused where it is met)
    return ScalarKey(key)


class Rejected:
    """Stands for a collection whose tag was refused; its problem is already reported."""

    def __repr__(self) -> str:
        return "<rejected>"


REJECTED = Rejected()


def load_tree(text: str, filename: str, spans: dict | None = None) -> tuple[Any, dict[KeyPath, int], list[Problem]]:
    """Parse ``text``; return ``(data, lines, problems)``.

    A collection with a tag that is not allowed (``!!python/object``, ``!!set``)
    is reported once and stands as :data:`REJECTED` in ``data``.

    With ``spans`` (a dict), every value's place in ``text`` is kept there too:
    ``path → (value start, value end, key start, key column)`` (character indices; for
    list items the key is the value), what an in-place save edits.

    ``data`` is None when the YAML cannot be parsed at all (the syntax error is
    the one problem). Duplicate keys are problems but parsing goes on, so that
    every problem of the file is reported at once.
    """
    size = len(text.encode("utf-8", "surrogatepass")) if len(text) > MAX_BYTES // 4 else len(text)  # bytes, not characters
    if size > MAX_BYTES:
        return None, {}, [Problem(filename, 1, "", f"the file is {size:,} bytes, more than a profile may be ({MAX_BYTES:,})")]
    try:
        loader = ProfileLoader(text)
        node = loader.get_single_node()
    except _TooBig as exc:
        return None, {}, [Problem(filename, exc.line, "", exc.message)]
    except yaml.YAMLError as exc:
        return None, {}, [_yaml_problem(exc, filename, text)]
    except RecursionError:  # bounded above; a last line of defence
        return None, {}, [Problem(filename, 1, "", f"nested too deeply (more than {MAX_DEPTH} levels)")]
    lines: dict[KeyPath, int] = {}
    problems: list[Problem] = []
    if node is None:
        loader.dispose()
        return None, lines, problems
    try:
        data = _walk(loader, node, (), lines, problems, filename, spans)
    except yaml.YAMLError as exc:
        return None, lines, problems + [_yaml_problem(exc, filename, text)]
    finally:
        loader.dispose()
    # anchors, aliases and tags found where no value is walked (in keys): still refused
    problems += [Problem(filename, line + 1, "", what) for (line, _), what in loader.refused.items()]
    if any(p.message.startswith(("the alias", "the anchor", "the tag")) for p in problems):
        return None, lines, sorted(problems, key=lambda p: p.line or 0)  # not plain data: read no further
    return data, lines, problems


def _yaml_problem(exc: yaml.YAMLError, filename: str, text: str) -> Problem:
    if isinstance(exc, yaml.reader.ReaderError):
        # a character YAML does not allow (NUL, ESC, form feed, ...): no mark, a position
        line = text[: exc.position].count("\n") + 1
        code = ord(exc.character) if isinstance(exc.character, str) else exc.character
        return Problem(filename, line, "", f"YAML syntax error: character U+{code:04X} is not allowed in YAML text")
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    line = mark.line + 1 if mark is not None else None
    what = getattr(exc, "problem", None) or str(exc)
    context = getattr(exc, "context", None)
    context_mark = getattr(exc, "context_mark", None)
    if context and context_mark is not None and context_mark is not mark and context_mark.line + 1 != line:
        # where the unclosed bracket or quote began, not only where YAML noticed
        context = f"{context} that starts at line {context_mark.line + 1}"
    message = f"YAML syntax error: {what}" + (f" ({context})" if context else "")
    return Problem(filename, line, "", message)


_PLAIN_TAGS = {
    yaml.MappingNode: "tag:yaml.org,2002:map",
    yaml.SequenceNode: "tag:yaml.org,2002:seq",
}


def _walk(loader, node, path: KeyPath, lines, problems, filename, spans=None, key_node=None):
    lines.setdefault(path, node.start_mark.line + 1)
    if spans is not None:
        key = key_node if key_node is not None else node
        spans[path] = (node.start_mark.index, node.end_mark.index, key.start_mark.index, key.start_mark.column)
    refused = loader.refused.pop((node.start_mark.line, node.start_mark.column), None)
    if refused is not None:
        for message in refused.split("; "):
            problems.append(Problem(filename, node.start_mark.line + 1, format_path(path), message))
    expected = _PLAIN_TAGS.get(type(node))
    if expected is not None and node.tag != expected:
        # tags on scalars are the safe constructor's to refuse; on collections we
        # walk by hand, so refuse them here (!!python/object, !!set, !!omap, ...)
        problems.append(
            Problem(filename, node.start_mark.line + 1, format_path(path), f"the tag {node.tag!r} is not allowed in a profile")
        )
        return REJECTED
    if isinstance(node, yaml.MappingNode):
        # Report equal keys among the mapping's own entries, before merging.
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = _key(loader, key_node)
            line = key_node.start_mark.line + 1
            try:
                hash(key)
            except TypeError:
                problems.append(Problem(filename, line, format_path(path), "a key must be a plain value"))
                continue
            if key in seen:
                problems.append(
                    Problem(
                        filename,
                        line,
                        format_path(path + (key,)),
                        f"duplicate key (first at line {seen[key]}); YAML would silently keep this one",
                    )
                )
            else:
                seen[key] = line
        loader.flatten_mapping(node)
        result: dict[Any, Any] = {}
        for key_node, value_node in node.value:
            key = _key(loader, key_node)
            try:
                hash(key)
            except TypeError:
                continue
            child = path + (key,)
            lines[child] = key_node.start_mark.line + 1
            result[key] = _walk(loader, value_node, child, lines, problems, filename, spans, key_node)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [
            _walk(loader, item, path + (i,), lines, problems, filename, spans) for i, item in enumerate(node.value)
        ]
    try:
        return loader.construct_object(node, deep=True)
    except _TooBig as exc:
        problems.append(Problem(filename, exc.line, format_path(path), exc.message))
        return REJECTED
