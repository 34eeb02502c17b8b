"""`walk --trace`: a walk's ticks as a trace — JSON Lines or MCAP (their keys and units:
docs/reference.md#trace-format-json-lines).

Both formats are written from the same records (:func:`trace_records`: a header, one
frame per tick, a summary — the JSON Lines trace, line by line). ``walk --trace x.mcap``
and ``trace convert x.jsonl x.mcap`` both hand such records to
:func:`spidercal.gait.mcap_trace.write_mcap`; :func:`read_trace` reads them back from a
JSON Lines file, checking every line.
"""

from __future__ import annotations

import json
import math
import os
import time
from pathlib import Path

from ..errors import BadInput
from ..kinematics import LEGS
from ..profile.model import Profile


def is_mcap(path) -> bool:
    """A trace is written as MCAP when its name ends in ``.mcap``; anything else is JSON Lines."""
    return Path(path).suffix.lower() == ".mcap"


def start_ns() -> int:
    """When a trace starts, ns since the Unix epoch: now, or ``SOURCE_DATE_EPOCH`` (whole
    seconds) when it is set, for files that come out the same on every run."""
    fixed = os.environ.get("SOURCE_DATE_EPOCH", "").strip()
    if not fixed:
        return time.time_ns()
    try:
        seconds = int(fixed)
    except ValueError:
        raise BadInput(f"SOURCE_DATE_EPOCH: '{fixed}' is not a whole number of seconds since 1970") from None
    if seconds < 0:
        raise BadInput(f"SOURCE_DATE_EPOCH: {seconds} is before 1970")
    return seconds * 1_000_000_000


def trace_records(profile: Profile, walk, start: int | None = None, mode: str = "walk") -> list[dict]:
    """The records of a walk (or a drive): a header, one frame per tick, a summary.

    Besides the keys every frame must have (docs/reference.md#trace-format-json-lines), a
    frame carries ``zmp_margin`` (cm: the zero-moment point over the planted feet),
    ``com`` / ``zmp`` (world x, z, cm) and, when the servos are aimed past their load's
    sag, ``sag`` (rad per joint: ``theta`` is where the leg is, ``q`` and ``us`` what is
    sent, ``theta = offset + q + sag``); the header
    names the ``gait`` and the ``start`` (ns since the Unix epoch: when the trace was
    written, just before the walk — an MCAP's stamps are ``start + t``); the summary
    adds ``min_zmp_margin`` and ``duration``.

    Every header names the ``mode`` (``walk`` or ``drive``), every frame the time its tick took
    to compute (``compute_ms``: for a planned walk, the planning time shared among its ticks);
    a drive's frames add ``cmd`` — the command the gait followed at that tick, after clipping
    (``vx``, ``vz`` cm/s, ``wz`` rad/s, as every angle in the trace). With ``SOURCE_DATE_EPOCH``
    set (a file that comes out the same on every run) ``compute_ms`` is 0.
    """
    dx, dz, phi = walk.command
    ticks = walk.ticks
    H = float(profile.body.height)

    def per_leg(a) -> dict:
        return {leg: [float(v) for v in a[i]] for i, leg in enumerate(LEGS)}

    records = [{"type": "header", "profile": profile.name, "rate_hz": float(profile.gait.rate_hz),
                "command": {"dx": dx, "dz": dz, "phi": phi}, "gait": walk.gait, "mode": mode,
                "start": start_ns() if start is None else int(start)}]
    if getattr(walk, "engine", "crawl") != "crawl":
        records[0]["engine"] = walk.engine  # a walk the drive engine made, a step at a time
    cmds = getattr(ticks, "cmd", None)
    compute = getattr(ticks, "compute_ms", None)
    if compute is None:
        each = 1e3 * float(getattr(walk, "plan_seconds", 0.0) or 0.0) / max(len(ticks.t), 1)
        compute = [each] * len(ticks.t)
    if os.environ.get("SOURCE_DATE_EPOCH", "").strip():
        compute = [0.0] * len(ticks.t)  # a file that comes out the same on every run holds no timings
    for k in range(len(ticks.t)):
        x, z, yaw = (float(v) for v in ticks.body[k])
        frame = {
            "type": "frame", "t": float(ticks.t[k]), "phase": ticks.phase[k],
            "body": {"x": x, "z": z, "yaw": yaw, "height": H},
            "stance": list(ticks.stance[k]),
            "feet": per_leg(ticks.feet[k]), "theta": per_leg(ticks.theta[k]),
            "q": per_leg(ticks.q[k]), "us": per_leg(ticks.us[k]),
            "margin": float(ticks.margin[k]),
        }
        if ticks.sag is not None:
            frame["sag"] = per_leg(ticks.sag[k])
        if ticks.zmp_margin is not None:
            frame["zmp_margin"] = float(ticks.zmp_margin[k])
            frame["com"] = [float(v) for v in ticks.com[k]]
            frame["zmp"] = [float(v) for v in ticks.zmp[k]]
        if cmds is not None:
            frame["cmd"] = {"vx": float(cmds[k][0]), "vz": float(cmds[k][1]), "wz": float(cmds[k][2])}
        frame["compute_ms"] = round(float(compute[k]), 4)
        records.append(frame)
    end = walk.final_pose
    records.append({"type": "summary", "steps": walk.steps,
                    "body": {"x": end[0], "z": end[1], "yaw": end[2]},
                    "min_margin": ticks.min_margin, "min_zmp_margin": ticks.min_zmp_margin,
                    "duration": ticks.duration})
    return records


def write_trace(path, profile: Profile, walk, option: str = "--trace", mode: str = "walk") -> None:
    """Write the walk's trace to ``path``: MCAP when it ends in ``.mcap``, else JSON Lines."""
    records = trace_records(profile, walk, mode=mode)
    if is_mcap(path):
        from .mcap_trace import write_mcap

        write_mcap(path, records, option=option)
    else:
        write_jsonl(path, records, option=option)


def write_jsonl(path, records: list[dict], option: str = "--trace") -> None:
    """One JSON object per line."""
    from ..fileio import atomic_write

    text = "".join(json.dumps(r) + "\n" for r in records)
    try:
        atomic_write(Path(path), text.encode("utf-8"))
    except OSError as exc:
        raise BadInput(f"{option}: cannot write {path}: {exc.strerror or exc}") from None


# -- reading a JSON Lines trace back (trace convert) ---------------------------------------

MAX_TRACE = 1_000_000_000  # bytes: a JSON Lines trace of hours (a walk writes ~90 kB a second)
_MCAP_MAGIC = b"\x89MCAP"


class _Bad(Exception):
    """One problem of one line; :func:`read_trace` adds the file and the line."""


def _number(value, what: str, finite: bool = True) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _Bad(f"{what} is not a number")
    if finite and not math.isfinite(value):
        raise _Bad(f"{what} is not a finite number")
    return float(value)


def _object(value, what: str, keys) -> dict:
    if not isinstance(value, dict):
        raise _Bad(f"{what} is not an object")
    missing = [k for k in keys if k not in value]
    if missing:
        raise _Bad(f"{what} has no {', '.join(missing)}")
    return value


def _per_leg(frame: dict, key: str) -> None:
    legs = _object(frame[key], key, LEGS)
    for leg in LEGS:
        values = legs[leg]
        if not isinstance(values, list) or len(values) != 3:
            raise _Bad(f"{key}.{leg} is not three numbers")
        for j, v in enumerate(values):
            _number(v, f"{key}.{leg}[{j}]")


def _check_header(r: dict) -> None:
    _object(r, "the header", ("profile", "rate_hz", "command"))
    if not isinstance(r["profile"], str):
        raise _Bad("the header's profile is not a name")
    if not _number(r["rate_hz"], "the header's rate_hz") > 0:
        raise _Bad("the header's rate_hz is not positive")
    command = _object(r["command"], "the header's command", ("dx", "dz", "phi"))
    for key in ("dx", "dz", "phi"):
        _number(command[key], f"command.{key}")
    if "gait" in r and not isinstance(r["gait"], str):
        raise _Bad("the header's gait is not a name")
    if "start" in r and (isinstance(r["start"], bool) or not isinstance(r["start"], int) or r["start"] < 0):
        raise _Bad("the header's start is not a whole number of ns since 1970")


#: the keys every frame has (docs/reference.md#trace-format-json-lines)
_FRAME_KEYS = ("t", "phase", "body", "stance", "feet", "theta", "q", "us", "margin")


def _check_frame(r: dict, previous_t: float | None) -> float:
    _object(r, "the frame", _FRAME_KEYS)
    t = _number(r["t"], "t")
    if previous_t is not None and not t > previous_t:
        raise _Bad(f"t {t:g} s does not come after the frame before ({previous_t:g} s)")
    if not isinstance(r["phase"], str):
        raise _Bad("phase is not text")
    body = _object(r["body"], "body", ("x", "z", "yaw", "height"))
    for key in ("x", "z", "yaw", "height"):
        _number(body[key], f"body.{key}")
    stance = r["stance"]
    if not isinstance(stance, list) or any(leg not in LEGS for leg in stance) or len(set(stance)) != len(stance):
        raise _Bad(f"stance is not a list of legs ({', '.join(LEGS)})")
    for key in ("feet", "theta", "q", "us") + (("sag",) if "sag" in r else ()):
        _per_leg(r, key)
    _number(r["margin"], "margin", finite=False)
    if "zmp_margin" in r:
        _number(r["zmp_margin"], "zmp_margin", finite=False)
    for key in ("com", "zmp"):
        if key in r:
            if not isinstance(r[key], list) or len(r[key]) != 2:
                raise _Bad(f"{key} is not two numbers (world x, z)")
            for v in r[key]:
                _number(v, key, finite=False)
    return t


def _check_summary(r: dict) -> None:
    _object(r, "the summary", ("steps", "body", "min_margin"))
    if isinstance(r["steps"], bool) or not isinstance(r["steps"], int):
        raise _Bad("the summary's steps is not a whole number")
    body = _object(r["body"], "the summary's body", ("x", "z", "yaw"))
    for key in ("x", "z", "yaw"):
        _number(body[key], f"body.{key}")
    for key in ("min_margin", "min_zmp_margin", "duration"):
        if r.get(key) is not None:
            _number(r[key], key, finite=False)


def read_trace(path) -> list[dict]:
    """The records of a JSON Lines trace (docs/reference.md#trace-format-json-lines), every
    line checked: a header first, frames whose ``t`` increases, a summary last. A file
    that cannot be read or a line that is not such a record is :class:`BadInput` naming
    the file and the line."""
    from ..untrusted import NotRead, read_regular

    path = Path(path)
    try:
        data = read_regular(path, MAX_TRACE)  # never more than the bound; a FIFO or a device: refused
    except NotRead as exc:
        if exc.kind == "folder":
            raise BadInput(f"{path}: is a folder, not a trace") from None
        if exc.kind == "too-big":
            raise BadInput(f"{path}: is {exc.size / 1e6:,.0f} MB, more than a trace may be ({MAX_TRACE / 1e6:,.0f} MB)") from None
        if exc.kind == "error":
            raise BadInput(f"{path}: cannot read it ({exc.reason.removeprefix('cannot read: ')})") from None
        raise BadInput(f"{path}: {exc.reason}") from None
    if data.startswith(_MCAP_MAGIC):
        raise BadInput(f"{path}: is an MCAP file already; give the JSON Lines trace (walk --trace FILE.jsonl)")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        line = data[:exc.start].count(b"\n") + 1
        raise BadInput(f"{path}:{line}: not UTF-8 text; a trace is JSON Lines (walk --trace FILE.jsonl)") from None
    records: list[dict] = []
    previous_t = None
    last = 0
    lines = text.split("\n")
    final = max((n for n, line in enumerate(lines, start=1) if line.strip()), default=0)
    for number, line in enumerate(lines, start=1):
        if not line.strip():
            continue
        last = number
        try:
            try:
                r = json.loads(line)
            except ValueError as exc:
                why = f"{getattr(exc, 'msg', exc)} at column {getattr(exc, 'colno', '?')}"
                raise _Bad(f"not JSON ({why})" + ("; was the trace cut short?" if number == final else "")) from None
            if not isinstance(r, dict):
                raise _Bad("not a JSON object")
            kind = r.get("type")
            if not records:
                if kind != "header":
                    raise _Bad("a trace starts with its header ({\"type\": \"header\", …}); "
                               + ("this line is a " + kind if isinstance(kind, str) else "this line has no type"))
                _check_header(r)
            elif records[-1]["type"] == "summary":
                raise _Bad("a line after the summary (the summary comes last)")
            elif kind == "frame":
                previous_t = _check_frame(r, previous_t)
            elif kind == "summary":
                _check_summary(r)
            elif kind == "header":
                raise _Bad("a second header")
            else:
                raise _Bad("the type is not frame or summary" if kind is not None else "a line without a type")
        except _Bad as exc:
            raise BadInput(f"{path}:{number}: {exc}") from None
        records.append(r)
    if not records:
        raise BadInput(f"{path}: empty; a trace starts with its header (walk --trace FILE.jsonl)")
    if records[-1]["type"] != "summary":
        raise BadInput(f"{path}:{last}: the trace ends without its summary (cut short?)")
    return records

