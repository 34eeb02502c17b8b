"""Shared fixtures: the reference profile, edited copies of it, and the CLI as a process."""

from __future__ import annotations

import os
import subprocess
import tempfile
import sys
from pathlib import Path

import pytest

from spidercal.profile import bundled_dir, parse_profile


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
def cli():
    return run_cli
