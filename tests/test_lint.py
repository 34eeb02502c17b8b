"""The lint (ruff, configured in pyproject.toml) runs with the tests, and its print ban bites."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def ruff(*args: str, stdin: str | None = None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "ruff", *args], cwd=ROOT, input=stdin, capture_output=True,
                          text=True, timeout=120)


def test_the_tree_is_clean():
    r = ruff("check", "spidercal", "tests", "benchmarks", "docs")
    assert r.returncode == 0, r.stdout + r.stderr


def test_the_library_may_not_print_but_the_cli_may():
    code = "def f():\n    print('hello')\n"
    library = ruff("check", "--stdin-filename", "spidercal/gait/probe.py", "-", stdin=code)
    assert library.returncode == 1 and "T201" in library.stdout, library.stdout
    cli = ruff("check", "--stdin-filename", "spidercal/cli/probe.py", "-", stdin=code)
    assert cli.returncode == 0, cli.stdout
