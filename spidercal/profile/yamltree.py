"""Read YAML into plain Python values plus a table of line numbers.

PyYAML's ``safe_load`` keeps the last of two equal keys without a word, and
forgets where each value came from. Here the document is *composed* by the safe
loader (no Python objects, no tags beyond YAML's own), then walked by hand:
equal keys in one mapping are reported, and every value's line is kept in a
table keyed by its path, e.g. ``("legs", "RF", "joints", 1, "offset")``.
Merge keys (``<<: *anchor``) work as in YAML: the mapping's own keys win.
"""

from __future__ import annotations

from typing import Any

import yaml

from ..errors import Problem

Path = tuple[Any, ...]


def format_path(path: Path) -> str:
    """``("legs", "RF", "joints", 1, "offset")`` → ``legs.RF.joints[1].offset``."""
    text = ""
    for part in path:
        if isinstance(part, int):
            text += f"[{part}]"
        else:
            text += ("." if text else "") + str(part)
    return text


class Rejected:
    """Stands for a collection whose tag was refused; its problem is already reported."""

    def __repr__(self) -> str:
        return "<rejected>"


REJECTED = Rejected()


def load_tree(text: str, filename: str) -> tuple[Any, dict[Path, int], list[Problem]]:
    """Parse ``text``; return ``(data, lines, problems)``.

    A collection with a tag that is not allowed (``!!python/object``, ``!!set``)
    is reported once and stands as :data:`REJECTED` in ``data``.

    ``data`` is None when the YAML cannot be parsed at all (the syntax error is
    the one problem). Duplicate keys are problems but parsing goes on, so that
    every problem of the file is reported at once.
    """
    try:
        loader = yaml.SafeLoader(text)
        node = loader.get_single_node()
    except yaml.YAMLError as exc:
        return None, {}, [_yaml_problem(exc, filename, text)]
    lines: dict[Path, int] = {}
    problems: list[Problem] = []
    if node is None:
        return None, lines, problems
    try:
        data = _walk(loader, node, (), lines, problems, filename)
    except yaml.YAMLError as exc:
        return None, lines, problems + [_yaml_problem(exc, filename, text)]
    finally:
        loader.dispose()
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


def _walk(loader, node, path: Path, lines, problems, filename):
    lines.setdefault(path, node.start_mark.line + 1)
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
            key = loader.construct_object(key_node, deep=True)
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
            key = loader.construct_object(key_node, deep=True)
            try:
                hash(key)
            except TypeError:
                continue
            child = path + (key,)
            lines[child] = key_node.start_mark.line + 1
            result[key] = _walk(loader, value_node, child, lines, problems, filename)
        return result
    if isinstance(node, yaml.SequenceNode):
        return [
            _walk(loader, item, path + (i,), lines, problems, filename) for i, item in enumerate(node.value)
        ]
    return loader.construct_object(node, deep=True)
