"""`spidercal validate PATH...` — check profiles, for people and for CI."""

from __future__ import annotations

import json
import math
import sys
from enum import Enum
from pathlib import Path
from typing import List, Optional

import typer

from . import app
from ..units import count
from ..untrusted import escaped
from .common import console, profile_option


class Format(str, Enum):
    text = "text"
    json = "json"
    github = "github"


VALIDATE_HELP = """\
Validate profiles: files, or folders searched for *.yaml / *.yml profiles.

Checks structure (legs, joints, channels, directions, limits, pulses), servo
travel, mount geometry, reach sectors (every point, on the ground and over the
whole swing, reachable within the joint limits) and the neutral stance.

Exit 0 when all are valid (warnings allowed unless --strict), 1 when any is
invalid, 2 when a file cannot be read or parsed. With no PATH, the bundled
reference profile is checked.
"""


@app.command("validate", help=VALIDATE_HELP)
def validate(
    paths: Optional[List[Path]] = typer.Argument(None, metavar="[PATH]...", help="Profile files or folders."),
    fmt: Format = typer.Option(Format.text, "--format", "-f", help="text (a report), json (see README), github (workflow annotations)."),
    strict: bool = typer.Option(False, "--strict", help="Treat warnings as failures."),
    profile: Optional[str] = profile_option(),
) -> int:
    from ..errors import BadInput
    from ..profile import resolve_profile
    from ..validation import validate_file

    files: list[Path] = []
    skipped: list[Path] = []
    given = list(paths or []) + ([resolve_profile(profile)] if profile is not None else [])
    for path in given or [resolve_profile(None)]:
        if not path.exists() and path.suffix == "" and len(path.parts) == 1:
            path = resolve_profile(str(path))  # a profile's name: myspider (myspider.yaml), or a bundled one
        if path.is_dir():
            found, other = _profiles_in(path)
            if not found:
                raise BadInput(f"{path}: no spidercal profiles in this folder (looked for *.yaml and *.yml with 'spidercal:')")
            files.extend(found)
            skipped.extend(other)
        else:
            files.append(path)
    reports = [validate_file(f) for f in files]
    code = _exit_code(reports, strict)
    if fmt is Format.json:
        sys.stdout.write(json.dumps(to_json(reports, strict, code), indent=2) + "\n")
    elif fmt is Format.github:
        for line in github_lines(reports, strict):
            sys.stdout.write(line + "\n")
    else:
        out = console()
        for report in reports:
            out.print(render_header(report, strict), soft_wrap=True)
            out.print(render_report(report, strict))
            # FILE:LINE lines stay whole (no wrapping), for editors and grep
            for line in render_findings(report):
                out.print(line, soft_wrap=True)
            out.print()
        if len(reports) > 1 or skipped:
            out.print(render_summary(reports, strict, skipped))
    raise typer.Exit(code)


def _profiles_in(folder: Path) -> tuple[list[Path], list[Path]]:
    from ..profile.yamltree import MAX_BYTES
    from ..untrusted import read_regular

    found, other = [], []
    for path in sorted(folder.rglob("*")):
        if path.suffix not in (".yaml", ".yml") or not path.is_file():
            continue
        if any(part.startswith(".") for part in path.relative_to(folder).parts):
            continue
        try:  # what a profile may hold at most (a larger file is refused by the validator)
            head = read_regular(path, MAX_BYTES, head=True).decode("utf-8", errors="replace")
        except OSError:
            found.append(path)  # let the validator say why it can't be read
            continue
        (found if any(line.startswith("spidercal:") for line in head.splitlines()) else other).append(path)
    return found, other


def _exit_code(reports, strict: bool) -> int:
    statuses = {r.status(strict) for r in reports}
    if "unreadable" in statuses:
        return 2
    if "invalid" in statuses:
        return 1
    return 0


# --- JSON ----------------------------------------------------------------


def _finite(value: float):
    return value if value is not None and math.isfinite(value) else None


def to_json(reports, strict: bool, code: int) -> dict:
    """The documented JSON document (README: "validate --format json")."""
    out = {"spidercal_validate": 1, "strict": strict, "exit_code": code, "profiles": []}
    for r in reports:
        item = {
            "file": r.file,
            "name": r.name,
            "status": r.status(strict),
            "errors": len(r.errors),
            "warnings": len(r.warnings),
            "checks": list(r.checks_run),
            "findings": [
                {"severity": f.severity, "check": f.check, "path": f.path, "line": f.line, "message": f.message}
                for f in r.findings
            ],
            "reach": {
                leg: {
                    "coverage": lr.coverage,
                    "samples": lr.samples,
                    "failing_points": lr.failing_points,
                    "worst_point": list(lr.worst_point),
                    "worst_joint": lr.worst_joint,
                    "worst_limit": lr.worst_limit,
                    "worst_margin": _finite(lr.worst_margin),
                    "worst_reason": lr.worst_reason,
                    "margins": {
                        servo: {"negative": _finite(neg), "positive": _finite(pos)}
                        for servo, (neg, pos) in lr.margins.items()
                    },
                }
                for leg, lr in r.reach.items()
            },
            "com": None
            if r.com is None
            else {"x": r.com[0], "y": r.com[1], "z": r.com[2], "mass_g": r.mass, "whole_robot": r.mass is not None},
            "stance": None
            if not r.stance
            else {
                "required_margin": r.required_margin,
                "lifts": [
                    {
                        "lifted": s.lifted,
                        "margin": s.margin,
                        "shift": None if s.shift is None else list(s.shift),
                        "shift_in_sectors": s.shift_in_sectors,
                        "load": s.load,
                        "load_servo": s.load_servo,
                    }
                    for s in r.stance
                ],
            },
        }
        out["profiles"].append(item)
    return out


# --- GitHub workflow annotations -------------------------------------------


def _escape_data(text: str) -> str:
    return text.replace("%", "%25").replace("\r", "%0D").replace("\n", "%0A")


def _escape_property(text: str) -> str:
    return _escape_data(text).replace(":", "%3A").replace(",", "%2C")


def github_lines(reports, strict: bool) -> list[str]:
    lines = []
    for r in reports:
        for f in r.findings:
            level = "error" if f.severity == "error" or strict else "warning"
            props = f"file={escaped(_escape_property(r.file))}"
            if f.line is not None:
                props += f",line={f.line}"
            props += f",title={_escape_property('spidercal ' + f.check)}"
            message = f"{f.path}: {f.message}" if f.path else f.message
            lines.append(f"::{level} {props}::{escaped(_escape_data(message))}")
        status = r.status(strict)
        lines.append(f"{escaped(r.file)}: {status} ({count(len(r.errors), 'error')}, {count(len(r.warnings), 'warning')})")
    return lines


# --- the readable report ---------------------------------------------------

_STYLE = {"valid": "bold green", "invalid": "bold red", "unreadable": "bold red"}


def _deg(value: float) -> str:
    """Degrees with one decimal, without a "-0.0" for rounding noise."""
    d = math.degrees(value)
    return f"{0.0 if abs(d) < 0.05 else d:.1f}°"


def _where(report, f) -> str:
    place = report.file if f.line is None else f"{report.file}:{f.line}"
    return escaped(f"{place}: {f.path}: " if f.path else f"{place}: ")


def render_header(report, strict: bool = False):
    """``NAME  FILE  STATUS (n errors, m warnings)``."""
    from rich.text import Text

    status = report.status(strict)
    head = Text()
    head.append(escaped(report.name or Path(report.file).name), style="bold")
    head.append(f"  {escaped(report.file)}  ", style="dim")
    head.append(status.upper(), style=_STYLE[status])
    counts = []
    if report.errors:
        counts.append(count(len(report.errors), "error"))
    if report.warnings:
        counts.append(count(len(report.warnings), "warning"))
    if counts:
        head.append(f" ({', '.join(counts)})")
    return head


def render_report(report, strict: bool = False):
    """A rich renderable: per-check marks, the reach and the stance tables."""
    from rich.console import Group
    from rich.table import Table
    from rich.text import Text

    parts = []

    if not report.unreadable:
        marks = Text("  ")
        for check in ("structure", "travel", "geometry", "reach", "stance"):
            found = [f for f in report.findings if f.check == check]
            if check not in report.checks_run:
                marks.append(f"{check} –  ", style="dim")
            elif any(f.severity == "error" for f in found):
                marks.append(f"{check} ✗  ", style="red")
            elif found:
                marks.append(f"{check} !  ", style="yellow")
            else:
                marks.append(f"{check} ✓  ", style="green")
        parts.append(marks)

    if report.reach:
        table = Table(title=None, box=None, pad_edge=False, show_edge=False, padding=(0, 2, 0, 0))
        table.add_column("  leg")
        table.add_column("coverage", justify="right")
        table.add_column("worst point (x, y, z) cm")
        table.add_column("closest limit, room")
        for j in (1, 2, 3):
            table.add_column(f"margin .{j}", justify="right")
        for leg, lr in report.reach.items():
            cov_style = "green" if lr.failing_points == 0 else "red"
            x, y, z = lr.worst_point
            limit = lr.worst_limit.replace("_limit", "")
            margin = "unreachable" if not math.isfinite(lr.worst_margin) else _deg(lr.worst_margin)
            cells = [f"  {leg}", Text(f"{lr.coverage:.1f}%", style=cov_style), f"({x:+6.2f}, {y:+5.2f}, {z:+6.2f})", f"{lr.worst_joint} {limit} {margin}"]
            for servo, (neg, pos) in lr.margins.items():
                m = min(neg, pos)
                cells.append(Text("–" if not math.isfinite(m) else _deg(m), style="red" if m < -1e-9 else ""))
            table.add_row(*cells)
        parts.append(
            Text(
                "  reach: every point of each sector, from the ground to the top of the swing, solved by IK; "
                "room = what is left to a joint limit (the sector's edges sit on joint 1's limits by design)",
                style="dim",
            )
        )
        parts.append(table)

    if report.stance:
        table = Table(box=None, pad_edge=False, show_edge=False, padding=(0, 2, 0, 0))
        table.add_column("  lifted")
        table.add_column("CoM margin", justify="right")
        table.add_column(f"body shift for {report.required_margin:g} cm", justify="right")
        loads = any(s.load is not None for s in report.stance)
        if loads:
            table.add_column("peak load", justify="right")
        for s in report.stance:
            ok = s.margin >= (report.required_margin or 0) - 1e-9
            shift = "none needed" if ok else ("impossible" if s.shift is None else f"{math.hypot(*s.shift):.2f} cm" + ("" if s.shift_in_sectors else " (leaves a sector)"))
            row = [f"  {s.lifted}", Text(f"{s.margin:+.2f} cm", style="green" if ok else "yellow"), shift]
            if loads:
                row.append("—" if s.load is None else f"{s.load:.0%} {s.load_servo}")
            table.add_row(*row)
        parts.append(Text("  stance: feet at their sector centres, one leg lifted", style="dim"))
        if report.com is not None:
            x, y, z = report.com
            who = (f"the whole robot's, {report.mass:g} g (the legs move it; each lift counts its leg up)"
                   if report.mass is not None else "body.com (no masses in the profile: the legs count as massless)")
            parts.append(Text(f"  centre of mass: ({x:+.2f}, {y:+.2f}, {z:+.2f}) cm, {who}", style="dim"))
        parts.append(table)

    return Group(*parts)


def render_findings(report) -> list:
    """One line per finding: ``  error FILE:LINE: path: message``."""
    from rich.text import Text

    lines = []
    for f in report.findings:
        line = Text("  ")
        line.append(f.severity, style="red" if f.severity == "error" else "yellow")
        line.append(f" {_where(report, f)}{escaped(f.message)}")
        lines.append(line)
    return lines


def render_summary(reports, strict: bool, skipped: list[Path]):
    from rich.text import Text

    statuses = [r.status(strict) for r in reports]
    text = Text(f"{len(reports)} profile{'s' * (len(reports) != 1)}: ")
    text.append(f"{statuses.count('valid')} valid", style="green")
    text.append(", ")
    text.append(f"{statuses.count('invalid')} invalid", style="red" if "invalid" in statuses else "")
    text.append(", ")
    text.append(f"{statuses.count('unreadable')} unreadable", style="red" if "unreadable" in statuses else "")
    if skipped:
        text.append(f"; skipped {len(skipped)} YAML file{'s' * (len(skipped) != 1)} without a 'spidercal:' key", style="dim")
    return text
