"""`spidercal walk --trace`: every promise checked from the trace itself (docs/reference.md, Trace format)."""

import json
import math

import numpy as np
import pytest

from spidercal.kinematics import LEGS, forward
from spidercal.profile import load

PROFILE = load()
CAL = PROFILE.calibration()
RATE = float(PROFILE.gait.rate_hz)
H = float(PROFILE.body.height)

COMMANDS = {
    "forward": ("0", "20", "0"),
    "thesis": ("20", "10", "30"),
    "sideways left": ("-15cm", "0", "0"),
    "half turn": ("0", "0", "180"),
    "full turn left": ("0", "0", "-360"),
    "back and turn": ("0", "-0.25m", "90deg"),
}


@pytest.fixture(scope="module", params=list(COMMANDS), ids=list(COMMANDS))
def walked(request, tmp_path_factory):
    from .. import conftest

    folder = tmp_path_factory.mktemp("walk")
    dx, dz, phi = COMMANDS[request.param]
    trace = folder / "trace.jsonl"
    r = conftest.run_main(  # in this process (a --fast walk: no clock to fake)
        "walk", "--dx", dx, "--dz", dz, "--phi", phi, "--fast", "--trace", str(trace), "--state", str(folder / "state.json")
    )
    assert r.returncode == 0, r.stdout + r.stderr
    lines = [json.loads(line) for line in trace.read_text().splitlines()]
    return lines, r.stdout


def arr(frame, key):
    return np.array([frame[key][leg] for leg in LEGS])


def test_trace_layout(walked):
    lines, _ = walked
    header, frames, summary = lines[0], lines[1:-1], lines[-1]
    assert header["type"] == "header" and header["profile"] == "komaromi-2022" and header["rate_hz"] == RATE
    assert set(header["command"]) == {"dx", "dz", "phi"} and header["gait"] == "crawl"
    assert summary["type"] == "summary" and {"type", "steps", "body", "min_margin"} <= set(summary)
    assert {"min_zmp_margin", "duration"} <= set(summary)
    assert frames and all(f["type"] == "frame" for f in frames)
    keys = {"type", "t", "phase", "body", "stance", "feet", "theta", "q", "us", "margin"}  # docs/reference.md, Trace format
    assert all(set(f) == keys | {"zmp_margin", "com", "zmp", "sag", "compute_ms"} for f in frames)  # and a drive's (docs/reference.md)
    t = np.array([f["t"] for f in frames])
    assert np.allclose(np.diff(t), 1 / RATE)  # one frame per tick, no gaps


def test_every_tick_agrees_with_kinematics_and_the_calibration_chain(walked):
    lines, _ = walked
    for f in lines[1:-1]:
        theta, q, us, feet, sag = arr(f, "theta"), arr(f, "q"), arr(f, "us"), arr(f, "feet"), arr(f, "sag")
        for i, leg in enumerate(LEGS):
            assert np.abs(forward(PROFILE.legs[leg].geometry, theta[i]) - feet[i]).max() < 1e-9
        # θ is where the leg is, q what its servo is told: it aims past θ by what it gives under its load
        assert np.abs(theta - CAL.offset - q - sag).max() < 1e-9
        assert np.abs(sag).max() < 0.06  # a few hundredths of a radian at most
        sigma = CAL.direction * (q - CAL.assembly_offset)
        assert np.abs(CAL.center_us + CAL.us_per_rad * sigma - us).max() < 1e-6
        for angle in (q, theta - CAL.offset):  # what is sent, and where the joint ends up
            assert (angle >= CAL.lower - 1e-9).all() and (angle <= CAL.upper + 1e-9).all()


def test_no_joint_turns_faster_than_its_servo(walked):
    lines, _ = walked
    q = np.array([arr(f, "q") for f in lines[1:-1]])
    per_tick = np.abs(np.diff(q, axis=0))
    assert (per_tick <= CAL.max_speed / RATE * (1 + 1e-9)).all()


def _world(body, foot):
    c, s = math.cos(body["yaw"]), math.sin(body["yaw"])
    x, z = foot[0], foot[2]
    return np.array([body["x"] + c * x + s * z, body["z"] - s * x + c * z])


def _radial(body, theta):
    """A leg's horizontal radial direction in the world: (sin θ1, cos θ1) turned by the yaw."""
    c, s = math.cos(body["yaw"]), math.sin(body["yaw"])
    x, z = math.sin(theta[0]), math.cos(theta[0])
    return np.array([c * x + s * z, -s * x + c * z])


def test_standing_feet_roll_without_slipping(walked):
    """A planted foot is a ball of body.foot_radius under the tip: as the tibia tilts by Δ(θ2 + θ3)
    the tip rolls r·Δ(θ2 + θ3) along the leg's radial direction — and does not otherwise move."""
    lines, _ = walked
    r = PROFILE.body.foot
    previous = {}
    rolled = []
    for f in lines[1:-1]:
        for leg in LEGS:
            foot = f["feet"][leg]
            theta = f["theta"][leg]
            if leg in f["stance"]:
                assert foot[1] == pytest.approx(-H, abs=1e-9)
                here = _world(f["body"], foot)
                if leg in previous:
                    body0, theta0, there = previous[leg]
                    u = 0.5 * (_radial(body0, theta0) + _radial(f["body"], theta))
                    roll = r * ((theta[1] + theta[2]) - (theta0[1] + theta0[2])) * u
                    assert np.abs(here - there - roll).max() < 1e-6, (f["phase"], leg)
                    rolled.append(float(np.linalg.norm(roll)))
                previous[leg] = (f["body"], theta, here)
            else:
                previous.pop(leg, None)
                assert foot[1] >= -H - 1e-9  # a swinging foot is never below the ground
    assert max(rolled) > 0  # the feet do roll: this test would see a foot that slid


def test_three_feet_down_keeps_the_margin(walked):
    lines, _ = walked
    need = float(PROFILE.gait.stability_margin)
    lifted = [f["margin"] for f in lines[1:-1] if len(f["stance"]) == 3]
    assert lifted and min(lifted) >= need - 1e-9
    assert lines[-1]["min_margin"] == pytest.approx(min(lifted))


def test_the_walk_ends_at_the_commanded_pose(walked):
    lines, stdout = walked
    cmd = lines[0]["command"]
    end = lines[-1]["body"]
    last = lines[-2]["body"]
    for body in (end, last):
        assert body["x"] == pytest.approx(cmd["dx"], abs=1e-3)
        assert body["z"] == pytest.approx(cmd["dz"], abs=1e-3)
        assert body["yaw"] == pytest.approx(cmd["phi"], abs=1e-4)
    assert "walked" in stdout and "plan:" in stdout


def test_impossible_walks_exit_1_and_bad_values_exit_2(cli, write_profile, reference_text, tmp_path):
    from ..conftest import edit

    far_back = write_profile(edit(reference_text, "com: [0.0, 3.0, -1.5]", "com: [0.0, 3.0, -12.0]"))
    state = tmp_path / "state.json"
    r = cli("walk", "--dz", "20", "--fast", "--profile", str(far_back), "--state", str(state))
    assert r.returncode == 1 and "nothing moved" in r.stderr and "lifting" in r.stderr
    assert not state.exists()  # refused before connecting: nothing moved
    for args, message in (
        (["--dz", "nan"], "--dz"),
        (["--dx", "3deg"], "--dx: '3deg' is an angle"),
        (["--phi", "2cm"], "--phi: '2cm' is a length"),
        (["--dz", "1e9"], "more than one command should ask"),
    ):
        r = cli("walk", *args, "--fast", "--state", str(state))
        assert r.returncode == 2 and message in r.stderr, (args, r.stderr)


def test_the_same_walk_streams_to_a_maestro(cli, tmp_path, fake_clock):
    from spidercal.backends.emulators import MaestroEmulator, start_pty_thread

    emulator = MaestroEmulator(channels=12, min_us=500, max_us=2500, clock=fake_clock.now)  # the CLI's clock
    path, stop = start_pty_thread(emulator)
    try:
        trace = tmp_path / "trace.jsonl"
        r = cli("walk", "--dz", "4", "--backend", "maestro", "--port", path, "--trace", str(trace))
        assert r.returncode == 0, r.stdout + r.stderr
        last = [json.loads(line) for line in trace.read_text().splitlines()][-2]
        sent = [emulator.target_us(ch) for ch in range(12)]
        want = [last["us"][leg][j] for leg in LEGS for j in range(3)]  # channels 0–11 in LEGS order
        assert sent == pytest.approx(want, abs=0.25)  # quarter-µs resolution
    finally:
        stop()


def test_walk_pose_is_the_same_walk_as_its_body_frame_command(cli, tmp_path):
    # ROS: 0.1 m forward, 0.05 m left, 45° left turn  →  dz 10, dx −5, phi −45°
    trace_pose, trace_cmd = tmp_path / "pose.jsonl", tmp_path / "cmd.jsonl"
    pose = "position: {x: 0.1, y: 0.05, z: 0}, orientation: {x: 0, y: 0, z: 0.3826834323650898, w: 0.9238795325112867}"
    r = cli("walk", "--pose", pose, "--fast", "--trace", str(trace_pose), "--state", str(tmp_path / "a.json"))
    assert r.returncode == 0, r.stderr
    r = cli("walk", "--dx", "-5", "--dz", "10", "--phi", "-45", "--fast", "--trace", str(trace_cmd), "--state", str(tmp_path / "b.json"))
    assert r.returncode == 0, r.stderr
    a = json.loads(trace_pose.read_text().splitlines()[-1])["body"]
    b = json.loads(trace_cmd.read_text().splitlines()[-1])["body"]
    assert (a["x"], a["z"], a["yaw"]) == pytest.approx((b["x"], b["z"], b["yaw"]), abs=1e-9)
    r = cli("walk", "--pose", pose, "--dz", "3", "--fast")
    assert r.returncode == 2 and "not both" in r.stderr


@pytest.mark.parametrize("name, signature", [("walk.png", b"\x89PNG"), ("walk.svg", b"<?xml")])
def test_walk_plot(cli, tmp_path, name, signature):
    out = tmp_path / name
    r = cli("walk", "--dz", "8", "--phi", "20", "--fast", "--plot", str(out), "--state", str(tmp_path / "s.json"))
    assert r.returncode == 0, r.stderr
    data = out.read_bytes()
    assert data.startswith(signature) and len(data) > 10_000
    if name.endswith(".svg"):
        assert b"<svg" in data


def test_walk_plot_needs_png_or_svg(cli, tmp_path):
    r = cli("walk", "--dz", "8", "--fast", "--plot", str(tmp_path / "walk.gif"), "--state", str(tmp_path / "s.json"))
    assert r.returncode == 2 and "write a .png or an .svg" in r.stderr
    assert not (tmp_path / "s.json").exists()  # refused before anything moved


def _hull(points: np.ndarray) -> np.ndarray:
    """Convex hull, counter-clockwise (Andrew's monotone chain), written out here."""
    pts = sorted(map(tuple, points))

    def half(seq):
        out = []
        for p in seq:
            while len(out) >= 2 and (out[-1][0] - out[-2][0]) * (p[1] - out[-2][1]) - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0]) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    return np.array(lower[:-1] + upper[:-1])


def _polygon_margin(corners: np.ndarray, point: np.ndarray) -> float:
    """Signed distance (cm, positive inside) of ``point`` to the nearest edge line of a
    counter-clockwise convex polygon."""
    edges = np.roll(corners, -1, axis=0) - corners
    rel = point - corners
    return float(np.min((edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]) / np.linalg.norm(edges, axis=1)))


def test_every_ticks_margin_is_its_support_polygons(walked):
    """The margin each frame reports, worked out here from that frame's own footholds: the
    hull of the planted feet (three or four) and the CoM's signed distance to its edges."""
    lines, _ = walked
    four = three = 0
    for f in lines[1:-1]:
        feet = np.array([_world(f["body"], f["feet"][leg]) for leg in f["stance"]])
        hull = _hull(feet)
        assert len(hull) == len(feet), f["phase"]  # every planted foot a corner: nothing tucked inside
        want = _polygon_margin(hull, np.array(f["com"]))
        assert f["margin"] == pytest.approx(want, abs=1e-6), (f["phase"], f["stance"])
        four += len(feet) == 4
        three += len(feet) == 3
    assert four and three  # both kinds of tick were checked
