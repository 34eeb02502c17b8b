"""Shared fixtures: the reference profile, edited copies of it, and the CLI — in this process
(``cli``: ``spidercal.cli.main`` on a clock whose sleeps pass at once) or as a real process
(``run_cli`` / ``cli_process``: where the process is the point: signals, a pty, the entry point)."""

from __future__ import annotations

import io
import os
import signal
import subprocess
import tempfile
import sys
import threading
import time
import traceback
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import pytest

import spidercal.clock

from spidercal.profile import bundled_dir, parse_profile


@pytest.fixture(scope="session", autouse=True)
def _gait_cache(tmp_path_factory):
    """The crawl's per-direction gaits are kept in a cache folder of this test session, never
    the user's (``$XDG_CACHE_HOME/spidercal``); processes the tests start inherit it."""
    where = os.environ.get("SPIDERCAL_CACHE") or str(tmp_path_factory.mktemp("gait-cache"))
    os.environ["SPIDERCAL_CACHE"] = where
    yield where


@pytest.fixture(scope="session")
def reference_path() -> Path:
    return bundled_dir() / "komaromi-2022.yaml"


@pytest.fixture(scope="session")
def reference_text(reference_path) -> str:
    return reference_path.read_text(encoding="utf-8")


@pytest.fixture
def reference(reference_text):
    return parse_profile(reference_text, "komaromi-2022.yaml")


def edit(text: str, old: str, new: str, count: int = 1) -> str:
    """Replace ``old`` by ``new`` in a profile text, insisting that ``old`` is there."""
    assert text.count(old) >= count, f"{old!r} not in the profile text"
    return text.replace(old, new, count)


def line_of(text: str, needle: str, occurrence: int = 1) -> int:
    """1-based line number of the ``occurrence``-th line containing ``needle``."""
    seen = 0
    for number, line in enumerate(text.splitlines(), start=1):
        if needle in line:
            seen += 1
            if seen == occurrence:
                return number
    raise AssertionError(f"{needle!r} not found")


@pytest.fixture
def write_profile(tmp_path):
    def write(text: str, name: str = "robot.yaml") -> Path:
        path = tmp_path / name
        path.write_text(text, encoding="utf-8")
        return path

    return write


def run_cli(*args: str, cwd: Path | None = None, env: dict | None = None, input: str | None = None):
    """Run ``python -m spidercal ARGS`` as a user would; returns the CompletedProcess."""
    full_env = dict(os.environ)
    full_env.pop("SPIDERCAL_DEBUG", None)
    full_env["COLUMNS"] = "160"
    if env:
        full_env.update(env)
    if not full_env.get("SPIDERCAL_STATE") and "XDG_STATE_HOME" not in (env or {}):
        # never the user's state folder (the dry-run state, the controllers' remembered
        # targets): a fresh one per command unless the test gives its own
        full_env["XDG_STATE_HOME"] = tempfile.mkdtemp(prefix="spidercal-state-")
    return subprocess.run(
        [sys.executable, "-m", "spidercal", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        env=full_env,
        input=input,
        timeout=120,
    )


@pytest.fixture
def cli_process():
    """The CLI as a real process (``python -m spidercal``)."""
    return run_cli


class FakeClock(spidercal.clock.Clock):
    """Real time, except that sleeps pass at once: :meth:`now` and :meth:`wall` jump ahead by
    every second slept. Pacing, power-up pauses, readback waits and liveness checks then run
    exactly as with the real clock, only without waiting; an emulator given ``clock=fake.now``
    (its servos move by this time too) stays in step with them."""

    def __init__(self) -> None:
        self.skipped = 0.0  # s slept so far (passed at once)

    def now(self) -> float:
        return time.monotonic() + self.skipped

    def sleep(self, seconds: float) -> None:
        if seconds > 0:
            self.skipped += seconds

    def wall(self) -> float:
        return time.time() + self.skipped


@pytest.fixture
def fake_clock(monkeypatch) -> FakeClock:
    """Every Rig and dry-run backend made in this test runs on a :class:`FakeClock`."""
    clock = FakeClock()
    monkeypatch.setattr(spidercal.clock, "DEFAULT", clock)
    return clock


@dataclass
class Ran:
    """What :func:`run_cli` returns, for a command run in this process."""

    args: list[str]
    returncode: int
    stdout: str
    stderr: str = field(default="")


def run_main(*args: str, cwd: Path | None = None, env: dict | None = None, input: str | None = None) -> Ran:
    """``spidercal.cli.main(args)`` in this process, with run_cli's signature and result: the
    environment, the folder and stdin as given, stdout and stderr captured; everything it
    changed (the environment, the folder, stdin, signal handlers, warnings) put back after.
    The clock is whatever ``spidercal.clock.DEFAULT`` is: the ``cli`` fixture's passes at once."""
    import contextlib

    from spidercal import cli as cli_module

    saved_env, saved_cwd, saved_stdin = dict(os.environ), os.getcwd(), sys.stdin
    saved_show, saved_signalled = warnings.showwarning, cli_module._signalled
    main_thread = threading.current_thread() is threading.main_thread()
    handlers = {n: signal.getsignal(n) for n in (signal.SIGTERM, signal.SIGHUP)} if main_thread else {}
    out, err = io.StringIO(), io.StringIO()
    try:
        os.environ.pop("SPIDERCAL_DEBUG", None)
        os.environ["COLUMNS"] = "160"
        os.environ.update(env or {})
        if not os.environ.get("SPIDERCAL_STATE") and "XDG_STATE_HOME" not in (env or {}):
            os.environ["XDG_STATE_HOME"] = tempfile.mkdtemp(prefix="spidercal-state-")
        if cwd is not None:
            os.chdir(cwd)
        sys.stdin = io.StringIO(input or "")
        cli_module._signalled = []
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = cli_module.main(list(args))
            except SystemExit as exc:  # as the process would end
                code = exc.code if isinstance(exc.code, int) else (0 if exc.code is None else 1)
            except Exception:  # noqa: BLE001 - what escapes main (--debug): Python's traceback, exit 1
                traceback.print_exc()
                code = 1
    finally:
        os.environ.clear()
        os.environ.update(saved_env)
        os.chdir(saved_cwd)
        sys.stdin = saved_stdin
        warnings.showwarning, cli_module._signalled = saved_show, saved_signalled
        for number, handler in handlers.items():
            signal.signal(number, handler)
    return Ran(list(args), int(code), out.getvalue(), err.getvalue())


@pytest.fixture
def run_in_process(fake_clock):
    """:func:`run_main` on this test's :class:`FakeClock`."""
    return run_main


@pytest.fixture
def cli(run_in_process):
    """The CLI, in this process (see :func:`run_in_process`)."""
    return run_in_process
