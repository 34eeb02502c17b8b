"""What the backends' tests share: the emulators served on pseudo-terminals."""

from __future__ import annotations

import sys

import pytest

from spidercal.backends.emulators import start_pty_thread

NO_PTY = sys.platform == "win32"  # the emulators are served on POSIX pseudo-terminals


@pytest.fixture
def pty_servers():
    """``serve(emulator, log=None)`` → the pty's path (start_pty_thread), every server stopped
    when the test ends. (test_faults has its own, which also hands back each server's stop.)"""
    stops = []

    def serve(emulator, log=None):
        if NO_PTY:
            pytest.skip("needs POSIX ptys")
        path, stop = start_pty_thread(emulator, log=log)
        stops.append(stop)
        return path

    yield serve
    for stop in reversed(stops):
        stop()
