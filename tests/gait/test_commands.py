"""Drive input: JSON Lines commands from a file (checked whole first) or a stream (deadman, end)."""

from __future__ import annotations

import io
import math
import os
import time

import pytest

from spidercal.errors import BadInput
from spidercal.gait import commands


def write(tmp_path, text, name="moves.jsonl"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def test_a_file_reads_whole_with_degrees_turned_to_radians(tmp_path):
    path = write(tmp_path, '{"t": 0, "vz": 10}\n\n{"t": 1.5, "vx": -2, "wz": 30}\n{"t": 3}\n')
    got = commands.read_file(path)
    assert [c.t for c in got] == [0.0, 1.5, 3.0]
    assert got[0].velocity == (0.0, 10.0, 0.0)
    assert got[1].vx == -2.0 and got[1].wz == pytest.approx(math.radians(30))
    assert got[2].velocity == (0.0, 0.0, 0.0) and got[2].line == 4


@pytest.mark.parametrize("text, where, why", [
    ('{"t": 0, "vz": 10}\nnot json\n', ":2:", "not a JSON object"),
    ('{"t": 0, "vz": "fast"}\n', ":1:", 'vz: "fast" is not a number'),
    ('{"t": 0, "vy": 3}\n', ":1:", "unknown field 'vy'"),
    ('{"vz": 3}\n', ":1:", "t is missing"),
    ('{"t": 2, "vz": 3}\n{"t": 1}\n', ":2:", "before the line above"),
    ('{"t": -1}\n', ":1:", "not a time"),
    ('[1, 2]\n', ":1:", "a command is a JSON object"),
    ('{"t": 0, "vz": 1e9}\n', ":1:", "beyond any crawl"),
    ('{"t": 0, "wz": NaN}\n', ":1:", "is not a number"),
    ('\n\n', "", "no commands"),
])
def test_a_bad_line_is_named(tmp_path, text, where, why):
    path = write(tmp_path, text)
    with pytest.raises(BadInput) as exc:
        commands.read_file(path)
    message = str(exc.value)
    assert f"{path}{where}" in message and why in message and "\n" not in message


def test_a_script_gives_each_command_at_its_time_and_ends_after_the_last(tmp_path):
    script = commands.Script(commands.read_file(write(tmp_path, '{"t": 0, "vz": 5}\n{"t": 1, "vz": 8}\n{"t": 2}\n')))
    cmd, ended = script.due(0.0)
    assert cmd.vz == 5 and not ended
    assert script.due(0.5) == (None, False)
    cmd, ended = script.due(1.0)
    assert cmd.vz == 8 and not ended
    cmd, ended = script.due(2.0)
    assert cmd.velocity == (0.0, 0.0, 0.0) and ended


class Clock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def wait_for(reader, t, cond, timeout=2.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        got = reader.due(t)
        if cond(got):
            return got
        time.sleep(0.005)
    raise AssertionError(f"never: last {got}")


def test_a_stream_takes_lines_as_read_and_ends_with_the_input():
    clock = Clock()
    reader = commands.StreamReader(io.BytesIO(b'{"vz": 7}\n{"t": 5, "vx": 1}\n'), clock)
    cmd, ended, quiet = wait_for(reader, 0.0, lambda g: g[0] is not None)
    assert cmd.vz == 7 and not quiet
    # the timed line waits for its time; the input has ended but a line is still to come
    assert reader.due(1.0)[1] is False
    cmd, ended, quiet = reader.due(5.0)
    assert cmd.vx == 1 and ended


def test_a_quiet_stream_trips_the_deadman_and_the_next_line_goes_on():
    clock = Clock()
    r_fd, w_fd = os.pipe()
    stream = os.fdopen(r_fd, "rb")
    reader = commands.StreamReader(stream, clock)
    os.write(w_fd, b'{"vz": 4}\n')
    wait_for(reader, 0.0, lambda g: g[0] is not None)
    assert reader.due(0.1)[2] is False
    clock.t = commands.DEADMAN + 0.1
    assert reader.due(0.6)[2] is True  # no line for longer than the deadman
    os.write(w_fd, b'{"vz": 6}\n')
    cmd, ended, quiet = wait_for(reader, 0.7, lambda g: g[0] is not None)
    assert cmd.vz == 6 and not quiet and not ended
    os.close(w_fd)
    wait_for(reader, 0.8, lambda g: g[1])


def test_a_bad_line_on_the_stream_is_raised_with_its_number():
    reader = commands.StreamReader(io.BytesIO(b'{"vz": 4}\n{"vz": oops}\n'), Clock())
    with pytest.raises(BadInput, match="stdin:2: not a JSON object"):
        wait_for(reader, 0.0, lambda g: False)
