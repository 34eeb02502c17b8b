"""`walk --trace`: a walk's ticks as JSON Lines (SPEC §3.3) — a header, one frame per tick, a summary."""

from __future__ import annotations

import json
from pathlib import Path

from ..kinematics import LEGS
from ..profile.model import Profile


def write_trace(path, profile: Profile, walk) -> None:
    """SPEC §3.3: a header, one frame per tick, a summary; JSON Lines.

    Beyond SPEC §3.3's keys, a frame carries ``zmp_margin`` (cm: the zero-moment
    point over the planted feet), ``com`` / ``zmp`` (world x, z, cm) and, when the
    servos are aimed past their load's sag, ``sag`` (rad per joint: ``theta`` is where
    the leg is, ``q`` and ``us`` what is sent, ``theta = offset + q + sag``); the header
    names the ``gait``; the summary adds ``min_zmp_margin`` and ``duration``.
    """
    from ..fileio import atomic_write

    dx, dz, phi = walk.command
    ticks = walk.ticks
    H = float(profile.body.height)

    def per_leg(a) -> dict:
        return {leg: [float(v) for v in a[i]] for i, leg in enumerate(LEGS)}

    rows = [json.dumps({"type": "header", "profile": profile.name, "rate_hz": float(profile.gait.rate_hz),
                        "command": {"dx": dx, "dz": dz, "phi": phi}, "gait": walk.gait})]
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
        rows.append(json.dumps(frame))
    end = walk.final_pose
    rows.append(json.dumps({"type": "summary", "steps": walk.steps,
                            "body": {"x": end[0], "z": end[1], "yaw": end[2]},
                            "min_margin": ticks.min_margin, "min_zmp_margin": ticks.min_zmp_margin,
                            "duration": ticks.duration}))
    try:
        atomic_write(Path(path), ("\n".join(rows) + "\n").encode("utf-8"))
    except OSError as exc:
        from ..errors import BadInput

        raise BadInput(f"--trace: cannot write {path}: {exc.strerror or exc}") from None
