"""Files that are not files (issue 18, item 6): /dev/zero, /dev/urandom, a FIFO, a sparse
gigabyte. Each is refused at once — exit 2, one line naming it — having read at most the
bound: never a hang, never gigabytes of memory.

Each command runs as a real process under a measuring parent (its peak memory is the
parent's RUSAGE_CHILDREN), with an address-space limit so that a regression fails with a
MemoryError instead of taking the machine's memory, and a timeout so that a hang fails
instead of hanging the suite. Bounds: at most 100 MB of memory and 1 s of CPU time (the
wall time is bounded generously: the machine is shared)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time

import pytest

from spidercal.untrusted import NotRead, escaped, read_regular

pytestmark = pytest.mark.skipif(not sys.platform.startswith("linux"), reason="Linux special files and rusage")

_MEASURE = r"""
import json, resource, subprocess, sys, time
limit = int(sys.argv[1])

def cap():
    resource.setrlimit(resource.RLIMIT_AS, (limit, limit))

started = time.monotonic()
try:
    r = subprocess.run(sys.argv[2:], capture_output=True, text=True, timeout=20, preexec_fn=cap)
    code, out, err = r.returncode, r.stdout, r.stderr
except subprocess.TimeoutExpired as exc:
    code, out, err = None, "", "timed out"
wall = time.monotonic() - started
use = resource.getrusage(resource.RUSAGE_CHILDREN)
print(json.dumps({"code": code, "out": out, "err": err, "wall": wall, "cpu": use.ru_utime + use.ru_stime,
                  "rss_mb": use.ru_maxrss / 1024}))
"""

AS_LIMIT = 1_500_000_000  # bytes of address space: numpy and its threads fit, 2.6 GB of /dev/zero does not


def measured(*args: str, cwd=None) -> dict:
    env = dict(os.environ)
    env.pop("SPIDERCAL_DEBUG", None)
    env.update(OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")  # a many-core machine's BLAS buffers fit the limit too
    r = subprocess.run([sys.executable, "-c", _MEASURE, str(AS_LIMIT), sys.executable, "-m", "spidercal", *args],
                       capture_output=True, text=True, timeout=60, env=env, cwd=cwd)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout)


def assert_refused_quickly(m: dict, needle: str) -> None:
    assert m["code"] == 2, m
    assert "Traceback" not in m["out"] + m["err"] and "internal error" not in m["out"] + m["err"], m
    assert needle in m["out"] + m["err"], m
    assert m["rss_mb"] <= 100, m
    assert m["cpu"] <= 1.0, m
    assert m["wall"] <= 5.0, m


@pytest.fixture
def fifo(tmp_path):
    path = tmp_path / "robot.yaml"
    os.mkfifo(path)
    return path


@pytest.fixture
def sparse(tmp_path):
    path = tmp_path / "huge.yaml"
    subprocess.run(["truncate", "-s", "1G", str(path)], check=True)
    return path


@pytest.mark.parametrize("command", [["validate"], ["profile", "show"]], ids=["validate", "profile-show"])
def test_dev_zero_as_a_profile_is_refused_at_once(command):
    m = measured(*command, "/dev/zero")
    assert_refused_quickly(m, "/dev/zero: is a character device, not a regular file")


def test_dev_urandom_as_a_profile_is_refused_at_once():
    m = measured("fk", "RF", "0", "0", "0", "--profile", "/dev/urandom")
    assert_refused_quickly(m, "/dev/urandom: is a character device, not a regular file")


@pytest.mark.parametrize("command", [["validate"], ["profile", "show"], ["reach"]], ids=["validate", "profile-show", "reach"])
def test_a_fifo_as_a_profile_is_refused_not_waited_on(fifo, command):
    m = measured(*command, str(fifo))
    assert_refused_quickly(m, f"{fifo}: is a named pipe (FIFO), not a regular file")


def test_a_sparse_gigabyte_profile_is_refused_by_its_size(sparse):
    m = measured("validate", str(sparse))
    assert_refused_quickly(m, f"{sparse}: the file is 1,073,741,824 bytes, more than a profile may be (1,000,000)")


def test_drive_input_that_is_not_a_regular_file_is_refused(tmp_path, fifo, sparse):
    for path, needle in (("/dev/zero", "is a character device, not a regular file"),
                         (str(fifo), "is a named pipe (FIFO), not a regular file (--input - reads standard input)")):
        m = measured("drive", "--input", path, "--backend", "dry-run", "--fast", cwd=tmp_path)
        assert_refused_quickly(m, f"--input: {path}: {needle}")
    big = tmp_path / "big.jsonl"
    subprocess.run(["truncate", "-s", "60M", str(big)], check=True)
    m = measured("drive", "--input", str(big), "--backend", "dry-run", "--fast", cwd=tmp_path)
    assert_refused_quickly(m, "is 63 MB; a command file is at most 50 MB")


def test_trace_convert_of_a_fifo_is_refused(tmp_path, fifo):
    m = measured("trace", "convert", str(fifo), str(tmp_path / "out.mcap"))
    # without the ROS extra the command refuses first, for the same exit code
    assert m["code"] == 2 and m["wall"] <= 5.0 and m["rss_mb"] <= 100, m


def test_a_fifo_in_a_folder_is_not_opened(tmp_path, reference_text):
    (tmp_path / "good.yaml").write_text(reference_text, encoding="utf-8")
    os.mkfifo(tmp_path / "pipe.yaml")  # not a regular file: not a profile the folder holds
    m = measured("validate", str(tmp_path))
    assert m["code"] == 0 and m["wall"] <= 20, m


# --- the reader itself ------------------------------------------------------------------------


def test_read_regular_reads_at_most_the_bound(tmp_path, fifo, sparse):
    small = tmp_path / "small"
    small.write_bytes(b"x" * 10)
    assert read_regular(small, 10) == b"x" * 10
    with pytest.raises(NotRead) as info:
        read_regular(small, 9)
    assert info.value.kind == "too-big" and info.value.size == 10
    assert read_regular(small, 4, head=True) == b"xxxx"
    started = time.perf_counter()
    for path, kind in (("/dev/zero", "special"), ("/dev/urandom", "special"), (fifo, "special"), (sparse, "too-big"),
                       (tmp_path, "folder"), (tmp_path / "nope", "missing")):
        with pytest.raises(NotRead) as info:
            read_regular(path, 1_000_000)
        assert info.value.kind == kind, (path, info.value)
        assert isinstance(info.value, OSError)
    assert time.perf_counter() - started < 0.5
    assert read_regular(sparse, 100, head=True) == b"\0" * 100


def test_escaped_shows_control_characters_as_escapes():
    assert escaped("plain Komáromi 2022 [red]x") == "plain Komáromi 2022 [red]x"
    assert escaped("\x1b[2J\x1b[31mX") == "\\x1b[2J\\x1b[31mX"
    assert escaped("a\rb\tc\nd\x7f\x9b\u202e\u2028") == "a\\rb\\tc\\nd\\x7f\\x9b\\u202e\\u2028"
    assert escaped("two\nlines\x07", newlines=True) == "two\nlines\\x07"
    assert escaped(3.5) == "3.5"


def test_a_backup_that_is_a_fifo_is_refused_by_restore_not_waited_on(tmp_path, reference_text):
    """``profile restore`` read the backup without bound or care: a FIFO there hung it."""
    profile = tmp_path / "robot.yaml"
    profile.write_text(reference_text, encoding="utf-8")
    os.mkfifo(tmp_path / "robot.yaml.bak")
    started = time.monotonic()
    r = subprocess.run([sys.executable, "-m", "spidercal", "profile", "restore", str(profile), "--yes"],
                       capture_output=True, text=True, timeout=20, cwd=tmp_path)
    assert time.monotonic() - started < 10
    assert r.returncode == 2, r.stdout + r.stderr
    assert "robot.yaml.bak: cannot read the backup (is a named pipe (FIFO)" in r.stderr and "nothing restored" in r.stderr
