"""`spidercal profile show|new|list|diff|restore` — look at a profile, start a new one, compare
two, put a backup back."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Optional

import typer

from ..untrusted import escaped
from . import app
from .common import console
from .common import one_profile, profile_argument, profile_option

profile_app = typer.Typer(
    help="Show, list, create, compare and restore profiles.",
    no_args_is_help=True,
    context_settings={"help_option_names": ["-h", "--help"]},
)
app.add_typer(profile_app, name="profile")


@profile_app.command("show")
def show(
    profile: Optional[str] = profile_argument(),
    deg: bool = typer.Option(False, "--deg", help="Show angles in degrees instead of radians."),
    profile_opt: Optional[str] = profile_option(),
) -> None:
    """Show a profile's geometry and calibration as tables, and where the file is."""
    from ..profile import load

    p = load(one_profile(profile, profile_opt))
    out = console()
    out.print(render_profile(p, deg, out.width))


def render_profile(p, deg: bool, width: int = 100):
    """The profile as rich renderables: its name and file, a summary of its servo, controller,
    body and gait, the legs' geometry, every joint's calibration, and the last changes."""
    from rich.console import Group
    from rich.text import Text

    head = Text()
    head.append(escaped(p.name), style="bold")
    head.append(f"  {escaped(p.source)}", style="dim")
    parts = [head]
    if p.description:
        parts.append(Text(escaped(p.description.strip(), newlines=True), style="dim"))
    parts += [_summary_text(p, deg), _geometry_table(p), _calibration_table(p, deg, width),
              Text("* not in the file: the edge of the servo's usable travel, q = assembly_offset ± range", style="dim")]
    parts += _history_parts(p)
    return Group(*parts)


def _angle_text(value: float, deg: bool) -> str:
    return f"{math.degrees(value):+.2f}°" if deg else f"{value:+.4f}"


def _written(value, deg: bool) -> str:
    """`` (0.34pi+0.02)`` — how a value was written, where that was an expression (rad only)."""
    text = getattr(value, "text", None)
    return f" ({escaped(text)})" if text and not deg else ""


def _summary_text(p, deg: bool):
    from rich.text import Text

    s, c, b, g = p.servo, p.controller, p.body, p.gait
    lo_us, hi_us = c.pulse_range
    return Text(
        f"servo {escaped(s.model)}: centre {s.center_us:g} µs, {s.us_per_rad:g} µs/rad, usable ±{_angle_text(s.range, deg).lstrip('+')}, "
        f"travel {math.degrees(s.travel):.0f}°, {s.max_speed:g} rad/s, {s.spline_teeth} teeth\n"
        f"controller {c.type}: {c.channel_count} channels, {c.baudrate} baud, pulses {lo_us:g}–{hi_us:g} µs\n"
        f"body height H {float(b.height):g} cm, centre of mass ({', '.join(f'{float(v):g}' for v in b.com)}) cm\n"
        f"gait: step height {float(g.step_height):g} cm, sector r {float(g.r_off):g}–{float(g.r_off + g.r_reach):g} cm over "
        f"{math.degrees(g.phi_op):.0f}°, stability margin {float(g.stability_margin):g} cm, {float(g.rate_hz):g} Hz"
    )


def _geometry_table(p):
    from rich.table import Table

    from ..kinematics import LEGS

    geo = Table(title="geometry (cm)", box=None, title_justify="left", padding=(0, 2, 0, 0))
    for col in ("leg", "mount x", "mount y", "mount z", "d1", "d2", "d3", "d3x"):
        geo.add_column(col, justify="left" if col == "leg" else "right")
    for leg in LEGS:
        if leg in p.legs:
            L = p.legs[leg]
            geo.add_row(leg, *(f"{float(v):+.4f}" for v in L.mount), *(f"{float(getattr(L, k)):g}" for k in ("d1", "d2", "d3", "d3x")))
    return geo


def _calibration_table(p, deg: bool, width: int):
    """Every joint's channel, offset, direction, assembly offset, limits and pulse range. At 80
    columns every value stays whole: one space between columns, numbers never cut, a value's
    written expression under it; below 100 columns the joint's name (RF.2 says it) goes."""
    from rich.table import Table

    from ..kinematics import JOINTS, LEGS, servo_chain
    from ..profile.model import JOINT_LABELS

    def ang(value: float) -> str:
        return _angle_text(value, deg)

    def written(value) -> str:
        return _written(value, deg)

    rows = []
    for leg in LEGS:
        if leg not in p.legs or len(p.legs[leg].joints) != 3:
            continue
        for j in JOINTS:
            jt = p.joint(leg, j)
            lo, hi = p.limits(leg, j)
            us = [servo_chain(p, leg, j).us(q) for q in (lo, hi)]
            neg = ang(lo) + (written(jt.negative_limit) if jt.negative_limit is not None else " *")
            pos = ang(hi) + (written(jt.positive_limit) if jt.positive_limit is not None else " *")
            rows.append((f"{leg}.{j}", JOINT_LABELS[j].split(" (")[0], str(jt.channel), ang(jt.offset) + written(jt.offset),
                         f"{jt.direction:+d}", ang(jt.assembly_offset), neg, pos, f"{min(us):.0f}–{max(us):.0f}"))
    unit = "°" if deg else "rad"
    cal = Table(title=f"calibration ({unit}; pulses in µs)", box=None, title_justify="left", padding=(0, 1, 0, 0))
    columns = ("servo", "joint", "ch", "offset", "dir", "assembly", "negative limit", "positive limit", "µs range")
    if width < 100:
        columns = columns[:1] + columns[2:]
        rows = [row[:1] + row[2:] for row in rows]
    for k, col in enumerate(columns):
        longest = max((len(word) for row in rows for word in row[k].split()), default=1)
        longest = max(longest, *(len(word) for word in col.split()))
        narrow = width < 100 and col != "joint"  # each column exactly as wide as its longest word
        cal.add_column(col, justify="left" if col in ("servo", "joint") else "right",
                       no_wrap=col in ("servo", "µs range"), min_width=None if col == "joint" else longest,
                       max_width=longest if narrow else None)
    for row in rows:
        cal.add_row(*row)
    return cal


def _history_parts(p) -> list:
    """The last ten changes, and how many there were, where the profile has any."""
    from rich.table import Table
    from rich.text import Text

    if not p.history:
        return []
    hist = Table(title="history", box=None, title_justify="left", padding=(0, 2, 0, 0))
    for col in ("when", "what", "old", "new", "note"):
        hist.add_column(col)
    for e in p.history[-10:]:
        hist.add_row(*(escaped(v) for v in (e.when, e.what, e.old, e.new, e.note or "")))
    parts = [hist]
    if len(p.history) > 10:
        parts.append(Text(f"(last 10 of {len(p.history)} changes)", style="dim"))
    return parts


@profile_app.command("new")
def new(
    name: str = typer.Argument(..., help="Name of the new profile; written to NAME.yaml (or to NAME if it ends in .yaml)."),
    source: Optional[str] = typer.Option(None, "--from", metavar="PROFILE", help="Start from this profile. Default: the reference robot."),
    force: bool = typer.Option(False, "--force", help="Overwrite an existing file (its old version is kept as .bak)."),
) -> None:
    """Create a new profile from an existing one, ready for calibration."""
    from ..errors import BadInput, Refused
    from ..profile import load, save_profile

    path = Path(name) if name.endswith((".yaml", ".yml")) else Path(f"{name}.yaml")
    profile_name = path.stem
    if not profile_name or any(ch in profile_name for ch in "\n\r\t"):
        raise BadInput(f"NAME: {name!r} is not a usable profile name")
    if path.exists() and not force:
        raise Refused(f"{path} already exists; nothing was written (use --force to replace it, keeping a .bak)")
    from .common import output_path

    output_path(path, "NAME")
    p = load(source)
    origin = escaped(p.name)
    p.history = []
    p.record("name", profile_name, note=f"created from {origin} ({p.source})")
    p.source, p.digest = None, None
    written = save_profile(p, path)
    console().print(f"wrote {written} (from {origin}); check it with: spidercal validate {written}")


@profile_app.command("list")
def list_profiles() -> None:
    """List the bundled profiles and where they are installed."""
    from ..profile import DEFAULT_PROFILE, bundled_profiles, read_profile

    out = console()
    for name, path in bundled_profiles().items():
        mark = " (default)" if name == DEFAULT_PROFILE else ""
        out.print(f"{escaped(name)}{mark}  {escaped(path)}")
        try:
            p = read_profile(path)
        except Exception:  # noqa: BLE001 - listing must not fail on one bad file
            continue
        if p.description:
            out.print(f"  {escaped(p.description.strip().splitlines()[0])}", style="dim")


# --- diff and restore ------------------------------------------------------------------

def _profile_argument(text: str, argument: str):
    """Read a profile named on the command line (a path, or a bundled profile's name);
    :class:`BadInput` (exit 2) names the argument."""
    from ..errors import BadInput
    from ..profile import bundled_profiles, read_profile, resolve_profile

    try:
        path = resolve_profile(text)
    except BadInput:
        names = ", ".join(bundled_profiles()) or "none"
        raise BadInput(f"{argument}: no file {text!r} and no bundled profile of that name (bundled: {names})") from None
    return read_profile(path)


def _label(d) -> str:
    if d.section == "calibration" and d.servo:
        return f"{d.servo} {d.field}"
    if d.section == "geometry" and d.servo:
        return f"{d.servo} {d.field}"
    return d.path


def render_differences(differences, a_title: str, b_title: str):
    """The differences as a table: field, A, B, unit (the profile's units)."""
    from rich.table import Table

    from ..profile.diff import shown

    table = Table(box=None, padding=(0, 2, 0, 0), show_edge=False)
    table.add_column("section")
    table.add_column("field")
    table.add_column(a_title, overflow="fold")
    table.add_column(b_title, overflow="fold")
    table.add_column("unit")
    for d in differences:
        table.add_row(d.section, escaped(_label(d)), escaped(shown(d.a, d.a_default)), escaped(shown(d.b, d.b_default)), d.unit)
    return table


def differences_json(differences) -> list[dict]:
    from ..profile.diff import as_json, shown

    return [
        {"section": d.section, "path": d.path, "servo": d.servo, "field": d.field, "unit": d.unit or None,
         "a": as_json(d.a), "b": as_json(d.b), "a_text": shown(d.a, d.a_default), "b_text": shown(d.b, d.b_default)}
        for d in differences
    ]


@profile_app.command("diff")
def diff(
    a: str = typer.Argument(..., metavar="A", help="The first profile: a file, or the name of a bundled profile."),
    b: str = typer.Argument(..., metavar="B", help="The second profile: a file, or the name of a bundled profile."),
    as_json: bool = typer.Option(False, "--json", help="Print the differences as JSON."),
) -> int:
    """The differences between two profiles, field by field (geometry, calibration per
    servo, controller, gait, history), in the profile's units. The parsed values are
    compared, not the text: comments, layout and how a number is written do not count.
    Exit 0 when they are the same, 1 when they differ (like diff)."""
    from ..profile.diff import diff_profiles
    from ..untrusted import json_text

    pa, pb = _profile_argument(a, "A"), _profile_argument(b, "B")
    found = diff_profiles(pa, pb)
    if as_json:
        doc = {"a": {"name": pa.name, "path": str(pa.source)}, "b": {"name": pb.name, "path": str(pb.source)},
               "equal": not found, "differences": differences_json(found)}
        typer.echo(json_text(doc, indent=1))
        return 1 if found else 0
    out = console()
    out.print(f"A: {escaped(pa.name)}  {escaped(pa.source)}")
    out.print(f"B: {escaped(pb.name)}  {escaped(pb.source)}")
    if not found:
        out.print("the same profile (no field differs)")
        return 0
    out.print(render_differences(found, "A", "B"))
    out.print(f"{len(found)} field{'s' * (len(found) != 1)} differ")
    return 1


@profile_app.command("restore")
def restore(
    profile: str = typer.Argument(..., metavar="PROFILE", help="The profile file whose backup (PROFILE.bak) to put back."),
    yes: bool = typer.Option(False, "--yes", "-y", help="Restore without asking."),
) -> int:
    """Put back the backup the last save kept (PROFILE.bak). Shows what it changes and
    asks first (unless --yes); the current file becomes the new backup, so a second
    restore undoes the first. Atomic, under the folder's save lock, with a history entry.
    No backup: exit 1; a backup that does not read as a profile is never restored (exit 2)."""
    import sys

    from ..errors import BadInput, Refused
    from ..profile import bundled_dir, bundled_profiles, resolve_profile
    from ..profile.restore import plan_restore, restore as restore_backup

    try:
        path = resolve_profile(profile)
    except BadInput:
        names = ", ".join(bundled_profiles()) or "none"
        raise BadInput(f"PROFILE: no file {profile!r} and no bundled profile of that name (bundled: {names})") from None
    if bundled_dir().resolve() in path.resolve().parents:
        raise Refused(f"{path.stem} is a bundled profile and is never written; nothing to restore")
    plan = plan_restore(path)
    out = console()
    if plan.identical:
        out.print(f"{plan.backup} holds exactly what {plan.path} holds: nothing to restore")
        return 0
    out.print(f"restore {plan.backup} over {plan.path}")
    if plan.current is None and plan.current_digest is None:
        out.print(f"{plan.path} does not exist: the backup becomes it")
    elif plan.current is None:
        out.print(f"{plan.path} does not read as a profile ({len(plan.current_problems)} problem(s)); the backup replaces it whole:")
        for line in plan.current_problems[:5]:
            out.print(f"  {escaped(line)}", soft_wrap=True)
    elif not plan.differences:
        out.print("the same profile in both (only comments or layout differ)")
    else:
        out.print(render_differences(plan.differences, "now", "after the restore"))
        out.print(f"{len(plan.differences)} field{'s' * (len(plan.differences) != 1)} change")
    if not yes:
        out.print(f"restore it? the current file becomes {plan.backup.name} [y/N]", end=" ")
        sys.stdout.flush()
        answer = sys.stdin.readline().strip().lower()
        if not sys.stdin.isatty():
            out.print(answer)
        if answer not in ("y", "yes"):
            out.print("nothing restored")
            return 1
    written = restore_backup(plan)
    out.print(f"restored {written} from its backup; the file it replaced is now {plan.backup.name} "
              f"(spidercal profile restore {written} again undoes this)" if plan.current_digest else
              f"restored {written} from its backup")
    return 0
