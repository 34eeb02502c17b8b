"""`spidercal fk`, `spidercal ik`, `spidercal reach` — the leg's geometry by hand."""

from __future__ import annotations

import json
import math
import sys
from typing import Optional

import typer

from . import app
from .common import angle, console, length, profile_option
from .common import NUMBERS, one_profile, profile_argument


def _chain_table(profile, leg: str, theta, deg: bool = False):
    """θ, q, σ, µs and the limits of one leg's three joints."""
    from rich.table import Table

    from ..kinematics import JOINTS, servo_chain

    table = Table(box=None, padding=(0, 2, 0, 0))
    for col in ("servo", "θ", "q", "σ", "µs", "limits (q)", ""):
        table.add_column(col, justify="right" if col not in ("servo", "") else "left")
    fmt = (lambda v: f"{math.degrees(v):+.2f}°") if deg else (lambda v: f"{v:+.4f}")
    for j in JOINTS:
        chain = servo_chain(profile, leg, j)
        q = chain.q(float(theta[j - 1]))
        sigma = chain.sigma(q)
        us = chain.us(q)
        lo, hi = profile.limits(leg, j)
        state = "" if lo - 1e-9 <= q <= hi + 1e-9 else "PAST LIMIT"
        table.add_row(f"{leg}.{j}", fmt(float(theta[j - 1])), fmt(q), fmt(sigma), f"{us:.1f}", f"{fmt(lo)} … {fmt(hi)}", state)
    return table


def _past_limits(profile, leg: str, theta) -> list[str]:
    from ..kinematics import JOINTS, servo_chain

    out = []
    for j in JOINTS:
        q = servo_chain(profile, leg, j).q(float(theta[j - 1]))
        lo, hi = profile.limits(leg, j)
        if q < lo - 1e-9:
            out.append(f"{leg}.{j} q {q:+.4f} rad is below negative_limit {lo:+.4f}")
        elif q > hi + 1e-9:
            out.append(f"{leg}.{j} q {q:+.4f} rad is above positive_limit {hi:+.4f}")
    return out


@app.command("fk", **NUMBERS)
def fk(
    leg: str = typer.Argument(..., help="RF, RB, LF or LB."),
    t1: str = typer.Argument(..., help="θ1, hip yaw (rad, or with a unit: 45deg, 0.25pi)."),
    t2: str = typer.Argument(..., help="θ2, hip pitch."),
    t3: str = typer.Argument(..., help="θ3, knee."),
    profile: Optional[str] = profile_option(),
    as_json: bool = typer.Option(False, "--json", help='Print the leg, its θ and the foot position as JSON.'),
) -> None:
    """Forward kinematics: kinematic angles θ (rad) → foot position (cm, body frame), eq. (2.1)."""
    import numpy as np

    from ..kinematics import forward
    from ..profile import load, parse_leg
    from ..validation import require_structure

    leg = parse_leg(leg)
    theta = np.array([angle(t, name) for t, name in ((t1, "T1"), (t2, "T2"), (t3, "T3"))])
    p = load(profile)
    require_structure(p)
    foot = forward(p.legs[leg].geometry, theta)
    if as_json:
        sys.stdout.write(json.dumps({"leg": leg, "theta": theta.tolist(), "foot": foot.tolist()}) + "\n")
        return
    out = console()
    out.print(f"{leg} foot at x {foot[0]:+.4f}  y {foot[1]:+.4f}  z {foot[2]:+.4f} cm (body frame)")
    out.print(_chain_table(p, leg, theta))
    for line in _past_limits(p, leg, theta):
        out.print(f"note: {line}", style="yellow")


@app.command("ik", **NUMBERS)
def ik(
    leg: str = typer.Argument(..., help="RF, RB, LF or LB."),
    x: str = typer.Argument(..., help="Foot x, to the right (cm, or with a unit: 20mm)."),
    y: str = typer.Argument(..., help="Foot y, up (the ground is at −body height)."),
    z: str = typer.Argument(..., help="Foot z, forward."),
    profile: Optional[str] = profile_option(),
    as_json: bool = typer.Option(False, "--json", help='Print the leg, its θ and the foot position as JSON.'),
) -> None:
    """Inverse kinematics: foot position (cm, body frame) → kinematic angles θ (rad).

    Exit 1 when the point is out of the leg's reach or past a joint limit.
    """
    import numpy as np

    from ..errors import Unreachable
    from ..kinematics import REACH_REASONS, inverse
    from ..profile import load, parse_leg
    from ..validation import require_structure

    leg = parse_leg(leg)
    foot = np.array([length(v, name) for v, name in ((x, "X"), (y, "Y"), (z, "Z"))])
    p = load(profile)
    require_structure(p)
    sol = inverse(p.legs[leg].geometry, foot, hip_zero=float(p.joint(leg, 1).offset), hip_range=p.hip_range(leg))
    if not sol.all_reachable:
        raise Unreachable(f"{leg} cannot reach ({foot[0]:+.2f}, {foot[1]:+.2f}, {foot[2]:+.2f}) cm: {REACH_REASONS[int(sol.reason)]}")
    theta = sol.theta
    past = _past_limits(p, leg, theta)
    if past:
        raise Unreachable(f"{leg} reaches ({foot[0]:+.2f}, {foot[1]:+.2f}, {foot[2]:+.2f}) cm only past its limits: " + "; ".join(past))
    if as_json:
        sys.stdout.write(json.dumps({"leg": leg, "theta": theta.tolist(), "foot": foot.tolist()}) + "\n")
        return
    out = console()
    out.print(f"{leg} θ = ({theta[0]:+.6f}, {theta[1]:+.6f}, {theta[2]:+.6f}) rad")
    out.print(_chain_table(p, leg, theta))


@app.command("reach")
def reach(
    profile: Optional[str] = profile_argument(),
    profile_opt: Optional[str] = profile_option(),
) -> None:
    """The largest reach sector (r_off, r_reach) each leg can serve at the profile's
    body height and step height, next to what the profile asks for."""
    from rich.table import Table
    from rich.text import Text

    from ..kinematics import LEGS
    from ..profile import load
    from ..reach import largest_sector
    from ..validation import require_structure

    p = load(one_profile(profile, profile_opt))
    require_structure(p)
    g = p.gait
    want_lo, want_hi = float(g.r_off), float(g.r_off + g.r_reach)
    out = console()
    out.print(
        f"{p.name}: body height {float(p.body.height):g} cm, step height {float(g.step_height):g} cm, "
        f"sector {math.degrees(g.phi_op):.0f}° wide; the profile asks for r {want_lo:g}–{want_hi:g} cm"
    )
    table = Table(box=None, padding=(0, 2, 0, 0))
    for col in ("leg", "r_off", "r_reach", "serves r (cm)", "joint 1 span", "profile's sector"):
        table.add_column(col, justify="left" if col in ("leg", "joint 1 span", "profile's sector") else "right")
    common_lo, common_hi = -math.inf, math.inf
    for leg in LEGS:
        ls = largest_sector(p, leg)
        if ls.r_off is None:
            table.add_row(leg, "–", "–", "nothing", "ok" if ls.phi_ok else "too narrow", Text("no", style="red"))
            common_lo, common_hi = math.inf, -math.inf
            continue
        lo, hi = ls.r_off, ls.r_off + ls.r_reach
        common_lo, common_hi = max(common_lo, lo), min(common_hi, hi)
        fits = ls.phi_ok and lo <= want_lo + 1e-9 and want_hi <= hi + 1e-9
        room = f"yes, {want_lo - lo:.2f} in / {hi - want_hi:.2f} out" if fits else "no"
        table.add_row(leg, f"{lo:.2f}", f"{ls.r_reach:.2f}", f"{lo:.2f}–{hi:.2f}", "ok" if ls.phi_ok else "too narrow", Text(room, style="green" if fits else "red"))
    out.print(table)
    if common_lo < common_hi:
        out.print(f"all four legs serve r_off {common_lo:.2f}, r_reach {common_hi - common_lo:.2f} cm (radial steps of 0.01 cm)")
    else:
        out.print("no radial band is served by all four legs at this body height and step height", style="red")
