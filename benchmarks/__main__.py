"""Run the benchmarks, print a table, write it as JSON.

    python -m benchmarks [--quick] [--json benchmarks/results.json]

Every figure is a median over repeated runs, and every comparison a ratio
measured in the same run (the machine is shared and noisy).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np


def median_time(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


# --- 1. IK throughput and accuracy ------------------------------------------------------


def bench_ik(quick: bool) -> list[dict]:
    from spidercal.kinematics import forward, inverse
    from spidercal.profile import load

    p = load()
    leg = "RF"
    geo = p.legs[leg].geometry
    off = np.array([float(p.joint(leg, j).offset) for j in (1, 2, 3)])
    lo, hi = np.array([p.limits(leg, j) for j in (1, 2, 3)]).T
    rng = np.random.default_rng(1)
    rows = []
    sizes = [1_000, 10_000, 100_000] if quick else [1_000, 10_000, 100_000, 1_000_000]
    for n in sizes:
        theta = rng.uniform(lo, hi, size=(n, 3)) + off
        feet = forward(geo, theta)
        seconds = median_time(lambda: inverse(geo, feet, off[0], p.hip_range(leg)), 3 if n >= 100_000 else 7)
        sol = inverse(geo, feet, off[0], p.hip_range(leg))
        err = float(np.abs(forward(geo, sol.theta) - feet).max())
        rows.append({"n": n, "solves_per_s": n / seconds, "max_round_trip_cm": err})
    # ikpy, the numeric solver, on the same kind of targets (a subset: it is slow)
    try:
        import ikpy.chain
        from ikpy.link import OriginLink, URDFLink
    except ImportError:
        return rows + [{"ikpy": "not installed: pip install '.[bench]'"}]
    d = p.legs[leg]
    links = [
        OriginLink(),
        URDFLink("hip_yaw", origin_translation=np.array(d.mount, dtype=float), origin_orientation=np.zeros(3), rotation=np.array([0, 1.0, 0])),
        URDFLink("hip_pitch", origin_translation=np.array([0, 0, float(d.d1)]), origin_orientation=np.zeros(3), rotation=np.array([1.0, 0, 0])),
        URDFLink("knee", origin_translation=np.array([0, 0, float(d.d2)]), origin_orientation=np.zeros(3), rotation=np.array([1.0, 0, 0])),
        URDFLink("tip", origin_translation=np.array([float(d.d3x), 0, float(d.d3)]), origin_orientation=np.zeros(3), rotation=None, joint_type="fixed"),
    ]
    chain = ikpy.chain.Chain(links, active_links_mask=[False, True, True, True, False])
    m = 50 if quick else 200
    theta = rng.uniform(lo, hi, size=(m, 3)) + off
    feet = forward(geo, theta)
    start = np.concatenate([[0.0], off, [0.0]])
    t0 = time.perf_counter()
    solved = [chain.inverse_kinematics(target, initial_position=start) for target in feet]
    ikpy_seconds = time.perf_counter() - t0
    ikpy_err = max(float(np.abs(chain.forward_kinematics(s)[:3, 3] - target).max()) for s, target in zip(solved, feet))
    ours = median_time(lambda: inverse(geo, feet, off[0], p.hip_range(leg)), 21)
    rows.append({"ikpy_n": m, "ikpy_solves_per_s": m / ikpy_seconds, "ikpy_max_error_cm": ikpy_err,
                 "ratio_same_targets": ikpy_seconds / ours,
                 "ratio_throughput": rows[-1]["solves_per_s"] / (m / ikpy_seconds)})
    return rows


# --- 2. planning -------------------------------------------------------------------------


def bench_planning(quick: bool) -> dict:
    """Plan + ticks + checks for the 2 m + 180° walk by the crawl (its time includes its
    quadratic programmes, the loads, the roll and every check)."""
    from spidercal.gait.walk import plan_walk
    from spidercal.profile import load

    p = load()
    out = {"walk": "2 m forward with a 180° turn at 50 Hz"}
    result = {}

    def run():
        w = plan_walk(p, 0.0, 200.0, math.pi, gait="crawl")
        result["ticks"] = len(w.ticks.t)
        result["attempts"] = w.attempts

    seconds = median_time(run, 1 if quick else 3)
    out["crawl"] = {"ticks": result["ticks"], "seconds": seconds, "ticks_per_s": result["ticks"] / seconds,
                    "attempts": result["attempts"]}
    return out


# --- 3. command latency ------------------------------------------------------------------


def bench_latency(quick: bool) -> list[dict]:
    env = dict(os.environ, SPIDERCAL_STATE=str(Path("/tmp") / f"spidercal-bench-{os.getpid()}.json"))
    # the command a person types: the installed entry point (python -m spidercal where there is none)
    script = Path(sys.executable).with_name("spidercal")
    spidercal = [str(script)] if script.exists() else [sys.executable, "-m", "spidercal"]
    commands = {
        "python -c pass": [sys.executable, "-c", "pass"],
        "spidercal --help": [*spidercal, "--help"],
        "spidercal validate": [*spidercal, "validate"],
        "spidercal walk --fast (dz 10)": [*spidercal, "walk", "--dz", "10", "--fast"],
    }
    repeat = 5 if quick else 15
    rows = []
    base = None
    for name, cmd in commands.items():
        def once():
            subprocess.run(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, check=True)

        once()  # warm the file cache
        seconds = median_time(once, repeat)
        base = seconds if base is None else base
        row = {"command": name, "median_ms": seconds * 1000, "over_python_ms": (seconds - base) * 1000}
        if name in START_UP_TARGETS_MS:  # issue 11: start-up over bare Python
            row["target_over_python_ms"] = START_UP_TARGETS_MS[name]
            row["met"] = row["over_python_ms"] <= START_UP_TARGETS_MS[name]
        rows.append(row)
    return rows


#: what a command may take over bare Python to start, answer and exit
START_UP_TARGETS_MS = {"spidercal --help": 100.0, "spidercal validate": 300.0}


# --- 4. streaming into the Maestro emulator ----------------------------------------------


def bench_streaming(quick: bool) -> dict:
    """A walk streamed at 50 Hz into the Maestro emulator, and (``ssc32``) into the SSC-32's,
    whose pulses are read back behind every frame: lateness against the schedule, slips, bytes."""
    out = _stream_into("maestro", quick)
    out["ssc32"] = _stream_into("ssc32", quick)
    return out


def _stream_into(kind: str, quick: bool) -> dict:
    from spidercal.backends.emulators import MaestroEmulator, Ssc32Emulator, start_pty_thread
    from spidercal.backends.maestro import MaestroBackend
    from spidercal.backends.ssc32 import Ssc32Backend
    from spidercal.gait.ticks import stance_q
    from spidercal.gait.walk import plan_walk
    from spidercal.kinematics import JOINTS, LEGS
    from spidercal.profile import load
    from spidercal.rig import Rig

    p = load()
    rx: list[bytes] = []
    emulator = MaestroEmulator(channels=12, min_us=500, max_us=2500) if kind == "maestro" else Ssc32Emulator()
    path, stop = start_pty_thread(emulator, log=lambda line: rx.append(bytes.fromhex(line[3:])) if line.startswith("rx ") else None)
    try:
        backend = MaestroBackend(path, channels=12, baud=115200) if kind == "maestro" else Ssc32Backend(path, baud=115200)
        rig = Rig(p, backend)
        ticks = plan_walk(p, 0.0, 12.0 if quick else 110.0, 0.0).ticks  # ~10 s at full size
        stamps: list[float] = []
        with rig:
            q0 = stance_q(p)
            rig.move({(leg, j): float(q0[i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}, speed_limit=6.0)
            rig.on_frame = lambda frame: stamps.append(time.perf_counter())
            rx.clear()
            t0 = time.perf_counter()
            rig.stream(ticks.q)
            rig.backend.moving()  # a round trip: everything sent has arrived
        period = 1.0 / float(p.gait.rate_hz)
        # against the schedule the first frame set: frame k is due k periods after it
        # (each stamp is taken once the frame has been written and drained to the port)
        lateness = np.array([s - (stamps[0] + k * period) for k, s in enumerate(stamps)]) * 1000
        gaps = np.diff(stamps) * 1000
        stream = b"".join(rx)
        if kind == "maestro":
            frames_seen = stream.count(bytes([0x9F, 12, 0]))
        else:
            frames_seen = stream.count(b"#0P")
        frame_bytes = len(stream) / max(1, frames_seen)  # frames and the questions behind them
    finally:
        stop()
    return {
        "frames": len(stamps),
        "seconds": stamps[-1] - t0 if stamps else 0.0,
        "achieved_hz": (len(stamps) - 1) / (stamps[-1] - stamps[0]) if len(stamps) > 1 else 0.0,
        "lateness_ms": {"p50": float(np.percentile(lateness, 50)), "p99": float(np.percentile(lateness, 99)), "max": float(lateness.max())},
        "min_gap_ms": float(gaps.min()) if len(gaps) else 0.0,
        "slips": rig.slips,
        "frames_received": frames_seen,
        "bytes_per_frame": frame_bytes,
        "link_use": frame_bytes * 10 / 115200 / period,  # 10 bits a byte on the wire
    }


# --- 5. gait speed: how fast the crawl walks -------------------------------------------

WALKS = {
    "forward": (0.0, 100.0, 0.0),
    "sideways": (100.0, 0.0, 0.0),
    "diagonal": (70.71, 70.71, 0.0),
    "backward": (0.0, -100.0, 0.0),
    "turn 180°": (0.0, 0.0, math.pi),
    "turn 360°": (0.0, 0.0, 2 * math.pi),
    "2 m + 180°": (0.0, 200.0, math.pi),
}
QUICK_WALKS = {"forward": (0.0, 30.0, 0.0), "turn 90°": (0.0, 0.0, math.pi / 2)}


def bench_gait(quick: bool = False) -> list[dict]:
    """Each walk planned by the crawl on the dry-run: speed (or turn rate), margins, the body's
    acceleration, the servos' torque share."""
    from spidercal.gait.walk import plan_walk
    from spidercal.profile import load

    p = load()
    rows = []
    for name, (dx, dz, phi) in (QUICK_WALKS if quick else WALKS).items():
        row = {"walk": name, "command": [dx, dz, phi]}
        w = plan_walk(p, dx, dz, phi, gait="crawl")
        row["crawl"] = {"seconds": w.duration, "cm_per_s": w.speed, "deg_per_s": math.degrees(w.turn_rate),
                        "min_margin": w.ticks.min_margin, "min_zmp_margin": w.ticks.min_zmp_margin,
                        "max_body_accel": w.ticks.max_body_accel, "max_torque_share": w.ticks.max_torque_share,
                        "steps": w.steps, "plan_seconds": w.plan_seconds}
        rows.append(row)
    return rows


# --- 6. the physics simulator: what the walks really do -----------------------------------


def bench_sim(quick: bool = False) -> list[dict]:
    """Each walk streamed at its own timing through the Rig into the MuJoCo model of the robot:
    the crawl, its servos aimed past their sag."""
    try:
        from spidercal.sim import SimBackend
    except ImportError:  # pragma: no cover - mujoco is in the test extra
        return [{"sim": "not installed: pip install '.[sim]'"}]
    from spidercal.gait.ticks import stance_q
    from spidercal.gait.walk import plan_walk
    from spidercal.kinematics import JOINTS, LEGS
    from spidercal.profile import load
    from spidercal.rig import Rig

    p = load()
    q0 = stance_q(p)
    rows = []
    for name, (dx, dz, phi) in (QUICK_WALKS if quick else WALKS).items():
        row = {"walk": name, "command": [dx, dz, phi],
               "tolerance_cm": 1.0 + 0.02 * math.hypot(dx, dz), "tolerance_deg": 2.0 + 0.05 * math.degrees(abs(phi))}
        w = plan_walk(p, dx, dz, phi, gait="crawl")
        backend = SimBackend(profile=p)
        rig = Rig(p, backend, realtime=False)
        t0 = time.perf_counter()
        with rig:
            rig.move({(leg, j): float(q0[i, j - 1]) for i, leg in enumerate(LEGS) for j in JOINTS}, speed_limit=1.0)
            backend.reset_metrics()
            rig.stream(w.ticks.q)
            r = backend.report(expected=w.final_pose)
        row["crawl"] = c = {"max_slip_cm": r.max_slip, "end_error_cm": r.position_error, "yaw_error_deg": r.yaw_error,
                            "max_tilt_deg": max(r.max_roll, r.max_pitch), "body_contacts": r.body_contacts,
                            "seconds": w.duration, "wall_seconds": time.perf_counter() - t0}
        row["crawl_within_targets"] = bool(c["max_slip_cm"] <= 0.5 and c["end_error_cm"] <= row["tolerance_cm"]
                                           and abs(c["yaw_error_deg"]) <= row["tolerance_deg"] and c["max_tilt_deg"] <= 5.0
                                           and c["body_contacts"] == 0)
        rows.append(row)
    return rows


# --- 7. the live drive engine -----------------------------------------------------------

DRIVES = [  # name, (vx, vz cm/s, wz °/s) asked; what issue 17 wants steady driving to reach (cm/s or °/s)
    ("forward", (0.0, 20.0, 0.0), 11.5), ("backward", (0.0, -20.0, 0.0), 11.5), ("sideways", (20.0, 0.0, 0.0), 12.0),
    ("diagonal", (14.0, 14.0, 0.0), 8.5), ("turn", (0.0, 0.0, 60.0), 45.0), ("arc", (0.0, 8.0, 20.0), None),
]


def drive_row(profile, robot, name, asked, target, seconds):
    """One command held from a stand for ``seconds``: what the body did over the last 3 s, and what
    each tick took to compute (the engine in this process: a tick that plans a step carries it)."""
    from spidercal.gait.drive import Drive
    from spidercal.gait.following import velocity

    d = Drive(profile, robot)
    d.command(asked[0], asked[1], math.radians(asked[2]))
    followed = d.followed
    started = time.perf_counter()
    ticks = [d.next_tick() for _ in range(int(seconds * robot.rate))]
    wall = time.perf_counter() - started
    vx, vz, wz = (float(v) for v in velocity(ticks, -int(3.0 * robot.rate) - 1, -1))  # the last 3 s, body frame
    wz = math.degrees(wz)
    ms = np.array([t.compute_ms for t in ticks])
    three = [t.margin for t in ticks if int(np.count_nonzero(t.planted)) == 3]
    speed = math.hypot(vx, vz)
    reached = abs(wz) if name == "turn" else speed
    return {"drive": name, "asked": list(asked), "followed": [followed[0], followed[1], math.degrees(followed[2])],
            "moved": [vx, vz, wz], "speed_cm_per_s": speed, "turn_deg_per_s": wz, "target": target,
            "met": None if target is None else bool(reached >= target),
            "min_margin": min(three) if three else None, "min_zmp_margin": min(t.zmp_margin for t in ticks),
            "max_load": max(float(t.load.max()) for t in ticks), "fallbacks": d.stats.fallbacks, "stops": d.stats.stops,
            "tick_ms": {"p50": float(np.percentile(ms, 50)), "p99": float(np.percentile(ms, 99)), "mean": float(ms.mean()),
                        "max": float(ms.max())},
            "step_ms": 1e3 * wall / max(d.steps, 1), "qp_ms": 1e3 * float(np.median(d.stats.qp_seconds))}


CHANGES = [  # name, (vx, vz cm/s, wz °/s) before, after: a change of command, 5 s into a drive
    ("faster", (0.0, 5.0, 0.0), (0.0, 10.0, 0.0)), ("slower", (0.0, 10.0, 0.0), (0.0, 5.0, 0.0)),
    ("reversal", (0.0, 10.0, 0.0), (0.0, -10.0, 0.0)), ("sideways to forward", (10.0, 0.0, 0.0), (0.0, 10.0, 0.0)),
    ("turn faster", (0.0, 0.0, 20.0), (0.0, 0.0, 40.0)), ("forward into an arc", (0.0, 10.0, 0.0), (0.0, 8.0, 17.0)),
    ("stop", (0.0, 10.0, 0.0), (0.0, 0.0, 0.0)),
]


def change_row(profile, robot, name, before, after) -> dict:
    """A command held 5 s, then another for 5 s: how soon the body's velocity (over a cycle, centred)
    has come half the way (issue 17: within 1.5 s)."""
    from spidercal.gait.drive import Drive
    from spidercal.gait.following import half_taken_up

    d = Drive(profile, robot)
    d.command(before[0], before[1], math.radians(before[2]))
    ticks = []
    for k in range(int(10.0 * robot.rate)):
        if k == int(5.0 * robot.rate):
            was = d.followed
            d.command(after[0], after[1], math.radians(after[2]))
        ticks.append(d.next_tick())
    cycle = d.envelope.gait(d.followed if any(d.followed) else was).cycle
    half = half_taken_up(ticks, 5.0, was, d.followed, cycle, d.envelope.rho)
    return {"change": name, "before": list(before), "after": list(after), "half_s": half,
            "met": half is not None and half <= 1.5, "fallbacks": d.stats.fallbacks}


WALKS_ON_DRIVE = [  # name, (dx, dz cm, phi °): walk --engine drive, planned whole (--plan)
    ("forward 1 m", (0.0, 100.0, 0.0)), ("backward 1 m", (0.0, -100.0, 0.0)), ("sideways 1 m", (100.0, 0.0, 0.0)),
    ("diagonal 1 m", (70.71, 70.71, 0.0)), ("turn 360°", (0.0, 0.0, 360.0)), ("turn 180°", (0.0, 0.0, 180.0)),
    ("2 m + 180°", (0.0, 200.0, 180.0)),
]


def walk_on_drive_row(profile, robot, name, move) -> dict:
    """A walk on the drive engine, all of it in this process: how long it walks, where it ends."""
    from spidercal.errors import Refused
    from spidercal.gait.walk import plan_drive_walk

    dx, dz, phi = move
    started = time.perf_counter()
    try:
        w = plan_drive_walk(profile, dx, dz, math.radians(phi), robot=robot)
    except Refused as why:
        return {"walk": name, "move": list(move), "refused": str(why)}
    seconds = time.perf_counter() - started
    end = w.final_pose
    return {"walk": name, "move": list(move), "duration_s": w.duration, "speed_cm_per_s": w.speed,
            "turn_deg_per_s": math.degrees(w.turn_rate), "off_goal_cm": math.hypot(end[0] - dx, end[1] - dz),
            "off_goal_deg": abs(math.degrees(end[2]) - phi), "max_load": w.ticks.max_torque_share,
            "min_zmp_margin": w.ticks.min_zmp_margin, "ticks": len(w.ticks.t), "plan_s": seconds,
            "ticks_per_s": len(w.ticks.t) / seconds}


def first_move_s(profile, robot, dz: float = 1000.0) -> float | None:
    """``walk --engine drive`` in real time: seconds from the engine's start (and the move given at
    once, as the walk does) to the first tick ready in which the body has moved, for a walk of ``dz`` cm."""
    from spidercal.gait.live import LiveDrive

    t0 = time.perf_counter()
    live = LiveDrive(profile, robot)
    try:
        live.go(0.0, dz, 0.0)
        for _ in range(200):
            tick = live.next_tick(wait=5.0)
            if tick is None:
                return None
            if abs(float(tick.com[1]) - float(robot.com_stance[1])) > 1e-3 or abs(float(tick.com[0]) - float(robot.com_stance[0])) > 1e-3:
                return time.perf_counter() - t0
    finally:
        live.close()
    return None


def command_at_rest_s(profile, robot, cmd=(10.0, 0.0, 0.0), standing: float = 2.0) -> dict:
    """The live drive at 50 Hz in real time, standing idle for ``standing`` s, then given ``cmd``:
    seconds until the control loop holds the first tick that moves, and in ticks."""
    from spidercal.gait.live import LiveDrive

    period = 1.0 / robot.rate
    live = LiveDrive(profile, robot)
    try:
        live.next_tick(wait=5.0)
        start = time.perf_counter()
        k = 0
        for k in range(1, int(standing * robot.rate)):
            time.sleep(max(0.0, start + k * period - time.perf_counter()))
            live.next_tick(wait=5.0)
        live.command(*cmd)
        given = time.perf_counter()
        for n in range(1, 200):
            time.sleep(max(0.0, start + (k + n) * period - time.perf_counter()))
            tick = live.next_tick(wait=5.0)
            if tick is None:
                return {"s": None, "ticks": None}
            if tick.phase != "stand":
                return {"s": time.perf_counter() - given, "ticks": n}
    finally:
        live.close()
    return {"s": None, "ticks": None}


def bench_drive(quick: bool = False) -> dict:
    """The drive engine on the bundled robot: steady speeds per direction and what a tick costs,
    then the live drive (the engine a step ahead in its own process) at 50 Hz in real time: what
    the control loop waits for a tick, ticks late, and the first tick after the first command."""
    from spidercal.gait.live import LiveDrive
    from spidercal.profile import load
    from spidercal.robot import Robot

    p = load()
    robot = Robot(p)
    seconds = 6.0 if quick else 10.0
    rows = [drive_row(p, robot, name, asked, target, seconds) for name, asked, target in (DRIVES[:1] if quick else DRIVES)]
    live = LiveDrive(p, robot)
    try:
        live.command(0.0, 10.0, 0.0)
        t0 = time.perf_counter()
        first = live.next_tick(wait=5.0)
        first_s = time.perf_counter() - t0
        waits, late = [], 0
        period = 1.0 / robot.rate
        start = time.perf_counter()
        for k in range(1, int((4.0 if quick else 10.0) * robot.rate)):
            due = start + k * period
            time.sleep(max(0.0, due - time.perf_counter()))
            w0 = time.perf_counter()
            tick = live.next_tick(wait=period)
            waits.append(time.perf_counter() - w0)
            if tick is None or time.perf_counter() - due > period / 2:
                late += 1
    finally:
        live.close()
    w = np.array(waits) * 1e3
    walks = [walk_on_drive_row(p, robot, name, move) for name, move in (WALKS_ON_DRIVE[:1] if quick else WALKS_ON_DRIVE)]
    return {"drives": rows, "live": {"first_tick_s": first_s, "ticks": len(waits) + 1, "late": late,
                                     "wait_ms": {"p50": float(np.percentile(w, 50)), "p99": float(np.percentile(w, 99)),
                                                 "max": float(w.max())}, "got_first": first is not None},
            "walks": walks, "walk_first_move_s": first_move_s(p, robot),
            "changes": [change_row(p, robot, *c) for c in (CHANGES[:1] if quick else CHANGES)],
            "command_at_rest": [command_at_rest_s(p, robot, cmd) for cmd in ((10.0, 0.0, 0.0), (0.0, 10.0, 0.0), (0.0, 0.0, 0.7))]}


BENCHES = {"ik": bench_ik, "planning": bench_planning, "latency": bench_latency, "streaming": bench_streaming,
           "gait": bench_gait, "sim": bench_sim, "drive": bench_drive}


def main() -> int:
    parser = argparse.ArgumentParser(prog="python -m benchmarks")
    parser.add_argument("--quick", action="store_true", help="fewer repeats and sizes")
    parser.add_argument("--json", default="benchmarks/results.json", help="where to write the table")
    parser.add_argument("--only", choices=sorted(BENCHES), action="append",
                        help="run only these (repeatable); the others keep their figures from the JSON file")
    args = parser.parse_args()
    results = {}
    if args.only and Path(args.json).exists():
        results = json.loads(Path(args.json).read_text())
    results["machine"] = {"python": platform.python_version(), "cpus": os.cpu_count(), "platform": platform.platform()}
    for name, bench in BENCHES.items():
        if not args.only or name in args.only:
            results[name] = bench(args.quick)
    print("IK (closed form, vectorised, RF leg, random reachable targets)")
    for row in results["ik"]:
        if "n" in row:
            print(f"  N {row['n']:>9,}  {row['solves_per_s'] / 1e6:8.2f} M solves/s  max round trip {row['max_round_trip_cm']:.1e} cm")
        elif "ikpy_n" in row:
            print(f"  ikpy on {row['ikpy_n']} targets: {row['ikpy_solves_per_s']:.0f} solves/s, max error {row['ikpy_max_error_cm']:.1e} cm; "
                  f"closed form {row['ratio_same_targets']:,.0f}x faster on those targets, "
                  f"{row['ratio_throughput']:,.0f}x in throughput at the largest N")
        else:
            print(f"  ikpy: {row['ikpy']}")
    pl = results["planning"]
    g = pl["crawl"]
    print(f"planning (crawl): {pl['walk']}: {g['ticks']} ticks in {g['seconds'] * 1000:.0f} ms = {g['ticks_per_s']:,.0f} ticks/s")
    print("command latency (median)")
    for row in results["latency"]:
        target = (f"; target +{row['target_over_python_ms']:.0f} ms: {'met' if row['met'] else 'MISSED'}"
                  if "target_over_python_ms" in row else "")
        print(f"  {row['command']:<32} {row['median_ms']:7.1f} ms  (+{row['over_python_ms']:.1f} ms over python{target})")
    st = results["streaming"]
    print(f"streaming into the Maestro emulator over a pty: {st['frames']} frames in {st['seconds']:.1f} s "
          f"({st['achieved_hz']:.1f} Hz); lateness p50 {st['lateness_ms']['p50']:.2f} ms, p99 {st['lateness_ms']['p99']:.2f} ms, "
          f"max {st['lateness_ms']['max']:.2f} ms; {st['frames_received']} frames received, {st['bytes_per_frame']:.0f} bytes each, "
          f"{st['link_use']:.0%} of a 115200-baud link")
    if "ssc32" in st:
        ss = st["ssc32"]
        print(f"  … and into the SSC-32's, every pulse read back behind every frame: {ss['frames']} frames ({ss['achieved_hz']:.1f} Hz); "
              f"lateness p50 {ss['lateness_ms']['p50']:.2f} ms, p99 {ss['lateness_ms']['p99']:.2f} ms, max {ss['lateness_ms']['max']:.2f} ms; "
              f"{ss['slips']} slips; {ss['bytes_per_frame']:.0f} bytes a tick with the read-back, {ss['link_use']:.0%} of a 115200-baud link")
    print("gait (the crawl's dry-run plans, bundled robot)")
    for row in results["gait"]:
        c = row["crawl"]
        moves = math.hypot(*row["command"][:2]) > 0
        rate = f"{c['cm_per_s']:5.2f} cm/s" if moves else f"{c['deg_per_s']:5.1f} °/s "
        torque = "" if c["max_torque_share"] is None else f", servos up to {c['max_torque_share']:.0%} of their stall torque"
        print(f"  {row['walk']:<11} {rate}, ZMP {c['min_zmp_margin']:+.2f} cm, body {c['max_body_accel'] / 100:4.2f} m/s²{torque}")
    print("in the physics simulator, at the walks' own timing (the crawl)")
    for row in results["sim"]:
        if "walk" not in row:
            print(f"  {row['sim']}")
            continue
        c = row["crawl"]
        print(f"  {row['walk']:<11} slip {c['max_slip_cm']:.2f} cm, end {c['end_error_cm']:.2f} cm / {c['yaw_error_deg']:+.1f}°, "
              f"tilt {c['max_tilt_deg']:.1f}°{'' if row['crawl_within_targets'] else ' (OUTSIDE the targets)'}")
    if "drive" in results:
        dr = results["drive"]
        print("drive (the live engine, bundled robot, each command held from a stand; the last 3 s)")
        for row in dr["drives"]:
            t = row["tick_ms"]
            reach = (f"{row['turn_deg_per_s']:+5.1f} °/s" if row["drive"] == "turn" else f"{row['speed_cm_per_s']:5.2f} cm/s"
                     + (f" {row['turn_deg_per_s']:+5.1f} °/s" if row["drive"] == "arc" else ""))
            target = "" if row["target"] is None else f" (target {row['target']:g}: {'met' if row['met'] else 'MISSED'})"
            print(f"  {row['drive']:<9} {reach}{target}; ZMP {row['min_zmp_margin']:+.2f} cm, load {row['max_load']:.0%}, "
                  f"fallbacks {row['fallbacks']}; tick p50 {t['p50']:.2f} p99 {t['p99']:.1f} mean {t['mean']:.2f} ms, "
                  f"{row['step_ms']:.0f} ms a step, QP {row['qp_ms']:.1f} ms")
        lv = dr["live"]
        print(f"  live at 50 Hz: first tick {lv['first_tick_s'] * 1e3:.0f} ms after the first command; the loop waited "
              f"p50 {lv['wait_ms']['p50']:.2f} p99 {lv['wait_ms']['p99']:.2f} ms for a tick; {lv['late']} of {lv['ticks']} late")
        for row in dr.get("changes", []):
            half = "never" if row["half_s"] is None else f"{row['half_s']:.2f} s"
            print(f"  change: {row['change']:<20} half taken up in {half} (target 1.5 s: {'met' if row['met'] else 'MISSED'}), "
                  f"fallbacks {row['fallbacks']}")
        for cmd, row in zip(("sideways", "forward", "turn"), dr.get("command_at_rest", [])):
            got = "(never)" if row["s"] is None else f"{row['s'] * 1e3:.0f} ms ({row['ticks']} ticks)"
            print(f"  live, standing idle, told to go {cmd}: the first tick that moves after {got}")
        print("walk --engine drive (planned whole, in this process)")
        for row in dr.get("walks", []):
            if "refused" in row:
                print(f"  {row['walk']:<13} REFUSED: {row['refused']}")
                continue
            print(f"  {row['walk']:<13} {row['duration_s']:6.2f} s ({row['speed_cm_per_s']:.2f} cm/s, {row['turn_deg_per_s']:.1f} °/s), "
                  f"{row['off_goal_cm']:.2f} cm and {row['off_goal_deg']:.2f}° off the goal, load {row['max_load']:.0%}, "
                  f"{row['ticks_per_s']:.0f} ticks/s")
        fm = dr.get("walk_first_move_s")
        print("  in real time, a 10 m walk's body moves in the first tick ready "
              + ("(none)" if fm is None else f"{fm * 1e3:.0f} ms after the engine started"))
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(results, indent=2) + "\n")
    print(f"written to {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
