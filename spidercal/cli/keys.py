"""Keys from the terminal: the terminal in cbreak mode for a live view, and what it sends as key names.

Every live view (``jog``, ``drive``, ``status --watch``) reads single key presses, so it puts the
terminal in cbreak mode (keys without Enter, Ctrl-C still a signal) with :func:`cbreak`, and turns
what arrives into key names with :func:`split_keys`.
"""

from __future__ import annotations

import contextlib

_SEQUENCES = {
    "\x1b[C": "right", "\x1b[D": "left", "\x1b[A": "up", "\x1b[B": "down",
    "\x1bOC": "right", "\x1bOD": "left", "\x1bOA": "up", "\x1bOB": "down",
    "\x1b[Z": "shift-tab", "\t": "tab",
}


def split_keys(data: str) -> list[str]:
    """Turn what the terminal sent into key names (escape sequences first)."""
    keys = []
    i = 0
    while i < len(data):
        for seq, name in _SEQUENCES.items():
            if data.startswith(seq, i):
                keys.append(name)
                i += len(seq)
                break
        else:
            keys.append(data[i])
            i += 1
    return keys


@contextlib.contextmanager
def cbreak(fd: int):
    """The terminal ``fd`` in cbreak mode for the block, as it was afterwards (however the block ends).

    Ctrl-C must not flush the terminal's output (NOFLSH): with a frame being written to a full
    pseudo-terminal, Linux's flush could leave that write — and every one after it — waiting for
    good (the drive view hung so in 1 of 4–6 runs of its pty test)."""
    import termios
    import tty

    saved = termios.tcgetattr(fd)
    try:
        tty.setcbreak(fd)
        attrs = termios.tcgetattr(fd)
        attrs[3] |= termios.NOFLSH
        termios.tcsetattr(fd, termios.TCSANOW, attrs)
        yield
    finally:
        termios.tcsetattr(fd, termios.TCSADRAIN, saved)
