"""What comes from outside: files a user names, and text that a file or a device holds.

:func:`read_regular` reads a file a user named within a bound: at most the bound (+1
byte, to know it was passed) is ever read, and only a regular file is read at all — a
FIFO would block every command forever, ``/dev/zero`` or ``/dev/urandom`` never ends, a
sparse file of a gigabyte is refused by its size before a byte of it is read.

:func:`escaped` is the one way a value from a file or a device reaches the terminal: a
control character (``ESC``, a carriage return, a C1 control, a bidirectional override)
is shown as its escape, ``\\x1b``, never sent raw. (Rich markup is never interpreted: the
consoles print with ``markup=False``, so ``[red]x`` prints as written.)
"""

from __future__ import annotations

import os
import stat
import unicodedata
from pathlib import Path


class NotRead(OSError):
    """A file that was not read; ``reason`` says why in a few words (without the file's
    name), ``kind`` is one of ``missing``, ``folder``, ``permission``, ``special`` (not a
    regular file), ``too-big`` (``size`` bytes, or more), ``error``."""

    def __init__(self, kind: str, reason: str, size: int | None = None):
        super().__init__(reason)
        self.kind, self.reason, self.size = kind, reason, size

    def __str__(self) -> str:
        return self.reason


_SPECIAL = (
    (stat.S_ISFIFO, "a named pipe (FIFO)"),
    (stat.S_ISCHR, "a character device"),
    (stat.S_ISBLK, "a block device"),
    (stat.S_ISSOCK, "a socket"),
)

_CHUNK = 1 << 20


def read_regular(path: str | Path, limit: int, head: bool = False) -> bytes:
    """The bytes of the regular file at ``path``, at most ``limit`` of them; :class:`NotRead`
    when it is missing, a folder, not a regular file (a FIFO, a device, a socket), larger
    than ``limit`` bytes or cannot be read. With ``head``, a larger file is not refused:
    its first ``limit`` bytes are the answer.

    The file is opened without blocking (a FIFO with no writer) and without becoming a
    controlling terminal; what it is, is asked of the open file (a symbolic link is
    followed once, and cannot be swapped between the look and the read)."""
    flags = os.O_RDONLY | getattr(os, "O_NONBLOCK", 0) | getattr(os, "O_NOCTTY", 0) | getattr(os, "O_CLOEXEC", 0)
    try:
        fd = os.open(path, flags)
    except FileNotFoundError:
        raise NotRead("missing", "no such file") from None
    except IsADirectoryError:
        raise NotRead("folder", "is a folder") from None
    except PermissionError:
        raise NotRead("permission", "permission denied") from None
    except OSError as exc:
        raise NotRead("error", f"cannot read: {exc.strerror or exc}") from None
    try:
        mode = os.fstat(fd)
        if stat.S_ISDIR(mode.st_mode):
            raise NotRead("folder", "is a folder")
        if not stat.S_ISREG(mode.st_mode):
            what = next((name for test, name in _SPECIAL if test(mode.st_mode)), "a special file")
            raise NotRead("special", f"is {what}, not a regular file")
        if mode.st_size > limit and not head:
            raise NotRead("too-big", f"is {mode.st_size:,} bytes, more than {limit:,}", mode.st_size)
        chunks: list[bytes] = []
        total = 0
        want = limit if head else limit + 1
        while total < want:
            chunk = os.read(fd, min(_CHUNK, want - total))
            if not chunk:
                break
            chunks.append(chunk)
            total += len(chunk)
        if total > limit:  # it grew since it was looked at
            raise NotRead("too-big", f"is more than {limit:,} bytes", max(total, mode.st_size))
        return b"".join(chunks)
    except NotRead:
        raise
    except OSError as exc:
        raise NotRead("error", f"cannot read: {exc.strerror or exc}") from None
    finally:
        os.close(fd)


# --- showing it ------------------------------------------------------------------------

#: categories shown as escapes: controls (C0, DEL, C1), format characters (bidirectional
#: overrides, zero-width ones), line and paragraph separators, lone surrogates
_HIDDEN = {"Cc", "Cf", "Zl", "Zp", "Cs"}
_NAMED = {"\n": "\\n", "\r": "\\r", "\t": "\\t"}
#: format characters that are part of writing, not a trick: the zero-width non-joiner and
#: joiner (Persian, Indic scripts, emoji sequences) and the soft hyphen
_SHOWN = {"\u200c", "\u200d", "\u00ad"}


def _escape(ch: str) -> str:
    if ch in _NAMED:
        return _NAMED[ch]
    code = ord(ch)
    if code < 0x100:
        return f"\\x{code:02x}"
    if code < 0x10000:
        return f"\\u{code:04x}"
    return f"\\U{code:08x}"


def escaped(value: object, newlines: bool = False) -> str:
    """``value`` as text that is safe to print: every control character shown as its
    escape (``\\x1b``, ``\\r``, ``\\u202e``), the rest as it is. With ``newlines``, line
    breaks stay (a multi-line description), every other control is still escaped."""
    text = value if isinstance(value, str) else str(value)
    if text.isprintable():  # the usual case: nothing to do
        return text
    out = []
    for ch in text:
        if ch == "\n" and newlines:
            out.append(ch)
        elif unicodedata.category(ch) in _HIDDEN and ch not in _SHOWN:
            out.append(_escape(ch))
        else:
            out.append(ch)
    return "".join(out)


def escaped_lines(text: str) -> list[str]:
    """``text`` cut at its line breaks, each line :func:`escaped` (a carriage return too)."""
    return [escaped(line) for line in text.split("\n")]


def _json_escape(ch: str) -> str:
    code = ord(ch)
    if code < 0x10000:
        return f"\\u{code:04x}"
    code -= 0x10000  # a surrogate pair, as JSON writes a character beyond the BMP
    return f"\\u{0xD800 + (code >> 10):04x}\\u{0xDC00 + (code & 0x3FF):04x}"


def json_text(doc: object, **options) -> str:
    """``json.dumps(doc, ensure_ascii=False, **options)`` with every control character that
    JSON leaves raw (DEL, C1 controls, bidirectional overrides, line separators) written as
    its ``\\uXXXX`` escape: the same JSON, letters still readable, nothing for a terminal
    to act on. (Outside strings JSON is ASCII: such a character can only be in a string.)"""
    import json

    text = json.dumps(doc, ensure_ascii=False, **options)
    if text.replace("\n", " ").isprintable():
        return text
    return "".join(_json_escape(ch) if ch != "\n" and unicodedata.category(ch) in _HIDDEN else ch for ch in text)
