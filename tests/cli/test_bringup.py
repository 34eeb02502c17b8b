"""Bring-up from the command line: jog, record, stand, home, relax — as a user runs them.

Every command runs as a user runs it, ``spidercal.cli.main`` in this process (the
``cli`` fixture: real code paths, a clock whose sleeps pass at once) on a writable copy
of the reference profile and a per-test dry-run state file, so nothing here ever
touches the bundled profile or ``~/.local/state``. Expected numbers are worked
out here from the profile text with the calibration chain (docs/reference.md), not taken from the library:

    σ  = direction · (q − assembly_offset)
    µs = center_us + us_per_rad · σ

The Maestro tests drive the real serial code over a pty against the emulator
running in this process, and decode every byte the CLI sent.
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
import yaml

import spidercal
from spidercal.backends.emulators import MaestroEmulator, start_pty_thread
from spidercal.profile import bundled_dir, read_profile

from ..conftest import line_of, edit

PI = math.pi
LEGS = ("RF", "RB", "LF", "LB")
QUADRANT = {"RF": (1, 1), "RB": (1, -1), "LF": (-1, 1), "LB": (-1, -1)}  # the thesis's table 2: (sx, sz)
# the thesis's table 3: the joint zeros (rad)
OFFSETS = {
    "RF": (0.25 * PI, -0.16 * PI, 0.5 * PI),
    "RB": (0.75 * PI, -0.16 * PI, 0.5 * PI),
    "LF": (-0.25 * PI, -0.16 * PI, 0.5 * PI),
    "LB": (-0.75 * PI, -0.16 * PI, 0.5 * PI),
}
RANGE = 0.34 * PI
RF2_POSITIVE = 0.34 * PI + 0.02  # thesis table 6
RF2_NEGATIVE = 0.02 - RANGE  # default: assembly_offset − range
# the thesis's table 6: (negative, positive); None is the default, assembly_offset ∓ 0.34π
LIMITS = {
    ("RF", 1): (-0.25 * PI, 0.25 * PI), ("RF", 2): (None, 0.34 * PI + 0.02), ("RF", 3): (None, 0.34 * PI - 0.1),
    ("RB", 1): (-0.25 * PI, 0.25 * PI), ("RB", 2): (-(0.34 * PI - 0.1), None), ("RB", 3): (-(0.34 * PI - 0.005), None),
    ("LF", 1): (-0.25 * PI, 0.25 * PI), ("LF", 2): (-(0.34 * PI - 0.02), None), ("LF", 3): (-(0.34 * PI - 0.05), None),
    ("LB", 1): (-0.25 * PI, 0.25 * PI), ("LB", 2): (None, 0.34 * PI + 0.02), ("LB", 3): (None, 0.34 * PI - 0.2),
}


# --- the calibration chain, from the profile text ------------------------------------


@dataclass(frozen=True)
class JointFacts:
    leg: str
    joint: int
    channel: int
    direction: int
    assembly_offset: float
    center_us: float
    us_per_rad: float

    @property
    def name(self) -> str:
        return f"{self.leg}.{self.joint}"

    def sigma(self, q: float) -> float:
        return self.direction * (q - self.assembly_offset)

    def us(self, q: float) -> float:
        return self.center_us + self.us_per_rad * self.sigma(q)

    def q(self, us: float) -> float:
        return self.direction * (us - self.center_us) / self.us_per_rad + self.assembly_offset

    def limits(self) -> tuple[float, float]:
        """The reference robot's limits in q (the thesis's table 6, defaults filled in)."""
        lo, hi = LIMITS[(self.leg, self.joint)]
        return (self.assembly_offset - RANGE if lo is None else lo, self.assembly_offset + RANGE if hi is None else hi)


def facts(profile: Path, leg: str, joint: int) -> JointFacts:
    """One joint's calibration read straight from the YAML (plain numbers in the reference file)."""
    doc = yaml.safe_load(profile.read_text(encoding="utf-8"))
    jt = doc["legs"][leg]["joints"][joint - 1]
    return JointFacts(
        leg,
        joint,
        int(jt["channel"]),
        int(jt["direction"]),
        float(jt["assembly_offset"]),
        float(doc["servo"]["center_us"]),
        float(doc["servo"]["us_per_rad"]),
    )


def all_facts(profile: Path) -> list[JointFacts]:
    return [facts(profile, leg, j) for leg in LEGS for j in (1, 2, 3)]


def flat(text: str) -> str:
    """Output with line wrapping undone (rich wraps non-terminal output at 100 columns)."""
    return " ".join(text.split())


def one_error_line(result) -> str:
    lines = result.stderr.splitlines()
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("spidercal: error: "), result.stderr
    assert "Traceback" not in result.stdout + result.stderr
    return lines[0]


JOG_LINE = re.compile(
    r"(?P<servo>[A-Z]{2}\.\d) at q (?P<q>[+-]\d+\.\d{4}) rad \(σ (?P<sigma>[+-]\d+\.\d{4}) rad, (?P<us>\d+\.\d) µs, read back\) on (?P<on>.*)"
)


def jog_line(result) -> dict:
    assert result.returncode == 0, result.stdout + result.stderr
    m = JOG_LINE.fullmatch(flat(result.stdout))
    assert m, result.stdout
    return m.groupdict()


# --- the bench: a profile copy, a state file, the CLI --------------------------------


@dataclass
class Bench:
    cli: object
    profile: Path
    state: Path
    xdg: Path

    def env(self, extra: dict | None = None) -> dict:
        # never the user's state: no SPIDERCAL_STATE from outside, XDG_STATE_HOME in tmp
        env = {"SPIDERCAL_STATE": "", "XDG_STATE_HOME": str(self.xdg)}
        env.update(extra or {})
        return env

    def run(self, *args: str, env: dict | None = None, state: bool = True):
        extra = ["--profile", str(self.profile)] + (["--state", str(self.state)] if state else [])
        return self.cli(*args, *extra, env=self.env(env))

    def jog(self, servo: str, *args: str):
        return self.run("jog", servo, *args)

    def channels(self) -> dict:
        doc = json.loads(self.state.read_text(encoding="utf-8"))
        assert doc["spidercal_dry_run"] == 1 and isinstance(doc["saved_at"], float)
        return doc["channels"]

    def channel(self, ch: int) -> dict:
        return self.channels()[str(ch)]


@pytest.fixture
def bench(cli, tmp_path, reference_text):
    profile = tmp_path / "robot.yaml"
    profile.write_text(reference_text, encoding="utf-8")
    xdg = tmp_path / "xdg-state"
    yield Bench(cli, profile, tmp_path / "dry-run.json", xdg)
    assert not (xdg / "spidercal" / "dry-run.json").exists(), "a command wrote the default dry-run state instead of the test's"


# --- jog -----------------------------------------------------------------------------

JOG_CASES = [
    # servo, option, value, q it must end at (computed below from the profile for --us)
    ("RF.2", "--to", "0.3", 0.3),  # direction −1, assembly 0.02
    ("RF.3", "--to", "-0.25", -0.25),  # direction +1, assembly −0.1
    ("LF.1", "--to", "10deg", math.radians(10)),  # direction −1, assembly −0.12, with a unit
    ("RB.2", "--us", "1650", None),  # direction +1, assembly 0.1
    ("LB.3", "--us", "1400", None),  # direction +1, assembly −0.1
]


@pytest.mark.parametrize("servo, option, value, q", JOG_CASES, ids=[f"{c[0]} {c[1]} {c[2]}" for c in JOG_CASES])
def test_jog_moves_and_prints_q_sigma_and_pulse(bench, servo, option, value, q):
    leg, joint = servo.split(".")
    f = facts(bench.profile, leg, int(joint))
    if q is None:
        q = f.q(float(value))
    got = jog_line(bench.jog(servo, option, value))
    assert got["servo"] == servo
    assert got["q"] == f"{q:+.4f}"
    assert got["sigma"] == f"{f.sigma(q):+.4f}"
    assert got["us"] == f"{f.us(q):.1f}"
    assert got["on"] == f"dry-run: 12 simulated channels, state in {bench.state}"
    # the simulated servo got exactly that pulse; it was off, so it jumped there
    ch = bench.channel(f.channel)
    assert ch["target"] == pytest.approx(f.us(q), abs=1e-6)
    assert ch["position"] == pytest.approx(f.us(q), abs=1e-6)
    others = {k: v for k, v in bench.channels().items() if k != str(f.channel)}
    assert all(v["target"] == 0.0 and v["position"] is None for v in others.values())


def test_jog_by_adds_to_where_the_servo_is(bench):
    f = facts(bench.profile, "RF", 2)
    assert jog_line(bench.jog("RF.2", "--to", "0.2"))["q"] == "+0.2000"
    got = jog_line(bench.jog("RF.2", "--by", "-0.05"))
    assert (got["q"], got["sigma"], got["us"]) == ("+0.1500", f"{f.sigma(0.15):+.4f}", f"{f.us(0.15):.1f}")
    got = jog_line(bench.jog("RF.2", "--by", "2deg"))
    q = 0.15 + math.radians(2)
    assert (got["q"], got["us"]) == (f"{q:+.4f}", f"{f.us(q):.1f}")
    assert bench.channel(1)["target"] == pytest.approx(f.us(q), abs=1e-6)


def test_jog_state_file_from_the_environment(bench, tmp_path):
    """SPIDERCAL_STATE names the state file when --state is not given."""
    state = tmp_path / "from-env.json"
    r = bench.run("jog", "RF.3", "--to", "0.1", env={"SPIDERCAL_STATE": str(state)}, state=False)
    assert jog_line(r)["on"] == f"dry-run: 12 simulated channels, state in {state}"
    f = facts(bench.profile, "RF", 3)
    assert json.loads(state.read_text())["channels"]["2"]["target"] == pytest.approx(f.us(0.1), abs=1e-6)
    assert not bench.state.exists()


def test_jog_by_on_a_servo_that_is_off_is_refused(bench):
    r = bench.jog("RF.2", "--by", "0.1")
    assert r.returncode == 1
    line = one_error_line(r)
    assert "RF.2 is off (no pulses)" in line and "--to or --us" in line
    assert all(v["target"] == 0.0 and v["position"] is None for v in bench.channels().values())


@pytest.mark.parametrize(
    "targets, named",
    [
        (("--to", "0.1", "--by", "0.1"), "--to and --by"),
        (("--to", "0.1", "--us", "1500"), "--to and --us"),
        (("--by", "0.1", "--us", "1500"), "--by and --us"),
        (("--to", "0.1", "--by", "0.1", "--us", "1500"), "--to and --by and --us"),
    ],
)
def test_jog_with_two_targets_is_bad_input(bench, targets, named):
    r = bench.jog("RF.2", *targets)
    assert r.returncode == 2
    assert one_error_line(r) == f"spidercal: error: {named}: give one target, not several"
    assert not bench.state.exists()  # not even connected


@pytest.mark.parametrize("name", ["rf2", "RF2", "rf.femur", "RF.2"])
def test_servo_names_people_write(bench, name):
    f = facts(bench.profile, "RF", 2)
    got = jog_line(bench.jog(name, "--to", "0.1"))
    assert (got["servo"], got["q"], got["us"]) == ("RF.2", "+0.1000", f"{f.us(0.1):.1f}")
    assert bench.channel(1)["target"] == pytest.approx(f.us(0.1), abs=1e-6)


@pytest.mark.parametrize("name", ["XX.9", "RF.4", "rf.foot"])
def test_unknown_servo_is_bad_input(bench, name):
    r = bench.jog(name, "--to", "0.1")
    assert r.returncode == 2
    line = one_error_line(r)
    assert f"unknown servo {name!r}" in line and "RB.2" in line
    assert not bench.state.exists()


# --- record --------------------------------------------------------------------------


def history(profile: Path) -> list[dict]:
    return yaml.safe_load(profile.read_text(encoding="utf-8"))["history"]


def joint_doc(profile: Path, leg: str, joint: int) -> dict:
    return yaml.safe_load(profile.read_text(encoding="utf-8"))["legs"][leg]["joints"][joint - 1]


ISO_UTC = re.compile(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ")


@pytest.mark.parametrize(
    "servo, us, expected, limit",
    [
        ("RF.2", 1519.81, 0.0311, "0.34pi+0.0311"),  # direction −1: assembly_offset = σ
        ("RF.3", 1560.5, -0.095, "0.34pi-0.095"),  # direction +1: assembly_offset = −σ
    ],
)
def test_record_zero_after_a_jog(bench, servo, us, expected, limit):
    leg, joint = servo.split(".")
    f = facts(bench.profile, leg, int(joint))
    sigma = (us - f.center_us) / f.us_per_rad
    assert round(-f.direction * sigma, 4) == expected  # the rule, worked by hand above
    jog_line(bench.jog(servo, "--us", str(us)))
    before = bench.profile.read_bytes()
    channels_before = bench.channels()

    r = bench.run("record", servo, "zero")
    assert r.returncode == 0, r.stderr
    old = f.assembly_offset
    shift = expected - old
    old_limit = {"RF.2": "0.34pi+0.02", "RF.3": "0.34pi-0.1"}[servo]
    why = f"shifted {shift:+.4f} rad with the zero (the same pulse on the robot)"
    assert flat(r.stdout) == (
        f"{servo} assembly_offset: {old:g} → {expected:g}; saved {bench.profile} (previous version in {bench.profile}.bak) "
        f"and positive_limit: {old_limit} → {limit} ({why})"
    )
    # exactly that value, the explicit limit kept where it is on the robot, the old file kept
    doc = joint_doc(bench.profile, leg, int(joint))
    assert doc["assembly_offset"] == expected
    assert Path(f"{bench.profile}.bak").read_bytes() == before
    after = facts(bench.profile, leg, int(joint))
    now_limit = read_profile(bench.profile).limits(leg, int(joint))[1]
    assert after.us(now_limit) == pytest.approx(f.us(f.limits()[1]), abs=1e-6)  # the same pulse
    entry, moved = history(bench.profile)
    assert entry["what"] == f"legs.{leg}.joints[{int(joint) - 1}].assembly_offset"
    assert (entry["old"], entry["new"]) == (old, expected)
    assert entry["note"] == f"spidercal record {servo} zero at {us:.2f} µs via dry-run"
    assert ISO_UTC.fullmatch(entry["when"])
    assert (moved["what"].rsplit(".", 1)[1], moved["old"], moved["new"]) == ("positive_limit", old_limit, limit)
    assert moved["note"] == f"spidercal record {servo} zero at {us:.2f} µs via dry-run: {why}"
    # the servo stayed where it was
    assert bench.channels() == channels_before
    # survives a reload, in the library and in behaviour: q = 0 is now that very pulse
    assert float(read_profile(bench.profile).joint(leg, int(joint)).assembly_offset) == expected
    got = jog_line(bench.jog(servo, "--to", "0"))
    assert got["q"] == "+0.0000"
    assert abs(bench.channel(f.channel)["target"] - us) <= f.us_per_rad * 0.5e-4 + 1e-9  # 4-decimal rounding


def test_record_limits_after_a_jog(bench):
    jog_line(bench.jog("RF.2", "--to", "0.5"))
    first = bench.profile.read_bytes()
    r = bench.run("record", "RF.2", "positive-limit")
    assert r.returncode == 0, r.stderr
    assert flat(r.stdout).startswith("RF.2 positive_limit: 0.34pi+0.02 → 0.5; saved ")
    assert Path(f"{bench.profile}.bak").read_bytes() == first

    jog_line(bench.jog("RF.2", "--to", "-0.4"))
    second = bench.profile.read_bytes()
    r = bench.run("record", "RF.2", "negative-limit")
    assert r.returncode == 0, r.stderr
    assert flat(r.stdout).startswith("RF.2 negative_limit: (default) → -0.4; saved ")
    assert Path(f"{bench.profile}.bak").read_bytes() == second

    doc = joint_doc(bench.profile, "RF", 2)
    assert (doc["negative_limit"], doc["positive_limit"]) == (-0.4, 0.5)
    h = history(bench.profile)
    assert [(e["what"], e["old"], e["new"]) for e in h] == [
        ("legs.RF.joints[1].positive_limit", "0.34pi+0.02", 0.5),
        ("legs.RF.joints[1].negative_limit", None, -0.4),
    ]
    assert all(e["note"].startswith("spidercal record RF.2 ") and e["note"].endswith(" via dry-run") for e in h)
    assert read_profile(bench.profile).limits("RF", 2) == (-0.4, 0.5)
    # the new limits are the ones jog now keeps to
    r = bench.jog("RF.2", "--to", "0.55")
    assert r.returncode == 1
    assert "RF.2: q +0.5500 rad is past its positive_limit +0.5000 rad; nothing moved" in one_error_line(r)
    r = bench.jog("RF.2", "--to", "-0.45")
    assert r.returncode == 1
    assert "past its negative_limit -0.4000 rad" in one_error_line(r)


def test_record_direction_flips_it(bench):
    before = bench.profile.read_bytes()
    r = bench.run("record", "RF.2", "direction")
    assert r.returncode == 0, r.stderr
    why = "(mirrored with the direction (the same pulses on the robot))"
    assert flat(r.stdout) == (f"RF.2 direction: -1 → 1; saved {bench.profile} (previous version in {bench.profile}.bak) "
                              f"and negative_limit: (default) → 0.04-(0.34pi+0.02) {why} and positive_limit: 0.34pi+0.02 → (default) {why}")
    doc = joint_doc(bench.profile, "RF", 2)
    assert doc["direction"] == 1
    # the explicit positive limit (820 µs on the robot) is now the negative one, still at 820 µs:
    # 2·a − (0.34π + 0.02) = −0.34π + 0.02, written so that one sees where it came from
    assert doc["negative_limit"] == "0.04-(0.34pi+0.02)" and "positive_limit" not in doc
    assert read_profile(bench.profile).limits("RF", 2)[0] == pytest.approx(RF2_NEGATIVE)
    assert Path(f"{bench.profile}.bak").read_bytes() == before
    entry = history(bench.profile)[0]
    assert (entry["what"], entry["old"], entry["new"]) == ("legs.RF.joints[1].direction", -1, 1)
    after = facts(bench.profile, "RF", 2)
    assert after.us(after.limits()[0]) == pytest.approx(820.0, abs=0.01)
    # the pulse for the same q now sits on the other side of the centre
    got = jog_line(bench.jog("RF.2", "--to", "0.3"))
    assert (got["sigma"], got["us"]) == ("+0.2800", f"{1500 + 636.62 * 0.28:.1f}")


def test_record_at_and_at_us(bench):
    f = facts(bench.profile, "RF", 2)
    r = bench.run("record", "RF.2", "positive-limit", "--at", "0.6")
    assert r.returncode == 0, r.stderr
    after_first = bench.profile.read_bytes()
    r = bench.run("record", "RF.2", "negative-limit", "--at-us", "1800")
    assert r.returncode == 0, r.stderr
    expected_negative = round(f.q(1800.0), 4)
    assert expected_negative == -0.4512
    assert Path(f"{bench.profile}.bak").read_bytes() == after_first
    r = bench.run("record", "RF.2", "zero", "--at", "3deg")
    assert r.returncode == 0, r.stderr
    expected_zero = round(0.02 - math.radians(3), 4)  # the angle that was called 3° becomes 0

    # the new zero moved both explicit limits by the same amount in q: the same pulses
    shift = expected_zero - 0.02
    doc = joint_doc(bench.profile, "RF", 2)
    assert (doc["positive_limit"], doc["negative_limit"], doc["assembly_offset"]) == pytest.approx(
        (0.6 + shift, expected_negative + shift, expected_zero), abs=1e-9)
    why = f": shifted {shift:+.4f} rad with the zero (the same pulse on the robot)"
    assert [(e["what"].rsplit(".", 1)[1], e["old"], e["new"], e["note"]) for e in history(bench.profile)] == [
        ("positive_limit", "0.34pi+0.02", 0.6, "spidercal record RF.2 positive-limit --at 0.6"),
        ("negative_limit", None, expected_negative, "spidercal record RF.2 negative-limit --at-us 1800"),
        ("assembly_offset", 0.02, expected_zero, "spidercal record RF.2 zero --at 3deg"),
        ("negative_limit", expected_negative, pytest.approx(expected_negative + shift, abs=1e-9), "spidercal record RF.2 zero --at 3deg" + why),
        ("positive_limit", 0.6, pytest.approx(0.6 + shift, abs=1e-9), "spidercal record RF.2 zero --at 3deg" + why),
    ]
    # no servo was asked: --at and --at-us never connect
    assert not bench.state.exists()


@pytest.mark.parametrize(
    "what, where, message",
    [
        ("negative-limit", ("--at", "0.3"), "RF.2: q +0.3000 rad is not below the joint's zero"),
        ("negative-limit", ("--at", "0"), "RF.2: q +0.0000 rad is not below the joint's zero"),
        ("positive-limit", ("--at", "-0.2"), "RF.2: q -0.2000 rad is not above the joint's zero"),
        ("negative-limit", (), "RF.2: q +0.3000 rad is not below the joint's zero"),  # after the jog
    ],
)
def test_record_a_limit_on_the_wrong_side_is_refused(bench, what, where, message):
    jog_line(bench.jog("RF.2", "--to", "0.3"))
    before = bench.profile.read_bytes()
    r = bench.run("record", "RF.2", what, *where)
    assert r.returncode == 1
    assert message in one_error_line(r)
    assert bench.profile.read_bytes() == before
    assert not Path(f"{bench.profile}.bak").exists()


def test_record_on_a_servo_that_is_off_is_refused(bench):
    before = bench.profile.read_bytes()
    r = bench.run("record", "RF.3", "zero")
    assert r.returncode == 1
    assert "RF.3 is off (no pulses): move it to the position first (jog)" in one_error_line(r)
    assert bench.profile.read_bytes() == before
    assert not Path(f"{bench.profile}.bak").exists()


def test_record_with_both_at_and_at_us_is_bad_input(bench):
    before = bench.profile.read_bytes()
    r = bench.run("record", "RF.2", "zero", "--at", "0.1", "--at-us", "1500")
    assert r.returncode == 2
    assert one_error_line(r) == "spidercal: error: --at and --at-us: give one, not both"
    assert bench.profile.read_bytes() == before


def test_record_on_the_bundled_default_profile_is_refused(cli, tmp_path):
    """Against the real bundled profile, with a record that could never be written anyway
    (past the nominal travel): the bundled refusal must come first."""
    bundled = bundled_dir() / "komaromi-2022.yaml"
    before = bundled.read_bytes()
    env = {"SPIDERCAL_STATE": "", "XDG_STATE_HOME": str(tmp_path / "xdg")}
    for profile in ([], ["--profile", "komaromi-2022"], ["--profile", str(bundled)]):
        r = cli("record", "RF.2", "positive-limit", "--at", "1.5", *profile, env=env)
        assert r.returncode == 1
        line = one_error_line(r)
        assert "komaromi-2022 is a bundled profile and is never written" in line
        assert "spidercal profile new myspider --from komaromi-2022" in line
    assert bundled.read_bytes() == before
    assert not (bundled.parent / "komaromi-2022.yaml.bak").exists()


def copy_of_spidercal(tmp_path: Path) -> Path:
    """spidercal and its bundled profiles copied to a folder: a bundled profile we may lose."""
    src = tmp_path / "src"
    package = Path(spidercal.__file__).resolve().parent
    shutil.copytree(package, src / "spidercal", ignore=shutil.ignore_patterns("__pycache__"))
    bundled = bundled_dir().resolve()
    if package not in bundled.parents:  # a source checkout: profiles/ beside the package
        shutil.copytree(bundled, src / bundled.name)
    probe = subprocess.run(
        [sys.executable, "-c", "from spidercal.profile import bundled_dir; print(bundled_dir())"],
        cwd=src, env={**os.environ, "PYTHONPATH": str(src)}, capture_output=True, text=True, timeout=60,
    )
    copied = Path(probe.stdout.strip())
    assert src in copied.parents, probe.stdout + probe.stderr
    return copied


def test_record_that_would_write_the_bundled_profile_is_refused(tmp_path):
    """A record that would really be written (a direction flip) against a copy of the package."""
    profiles = copy_of_spidercal(tmp_path)
    target = profiles / "komaromi-2022.yaml"
    before = target.read_bytes()
    env = {**os.environ, "PYTHONPATH": str(tmp_path / "src"), "SPIDERCAL_STATE": str(tmp_path / "s.json")}
    env.pop("SPIDERCAL_DEBUG", None)
    r = subprocess.run(
        [sys.executable, "-m", "spidercal", "record", "RF.2", "direction"],
        cwd=tmp_path / "src", env=env, capture_output=True, text=True, timeout=60,
    )
    assert r.returncode == 1
    assert "komaromi-2022 is a bundled profile and is never written" in one_error_line(r)
    assert target.read_bytes() == before
    assert sorted(p.name for p in profiles.iterdir()) == ["komaromi-2022.yaml"]


def test_record_output_keeps_a_long_path_whole(cli, tmp_path, reference_text):
    """Regression (bug at c07bec7): output to a pipe went through a rich Console 100 columns wide
    without soft_wrap, so a path longer than that was broken across lines, mid-name."""
    folder = tmp_path / ("calibration_sessions_of_the_second_robot_" * 2) / "left_side"
    folder.mkdir(parents=True)
    profile = folder / "robot.yaml"
    profile.write_text(reference_text, encoding="utf-8")
    assert len(str(profile)) > 100
    r = cli("record", "RF.2", "positive-limit", "--at", "0.5", "--profile", str(profile))
    assert r.returncode == 0, r.stderr
    assert f"saved {profile} (previous version in {profile}.bak)" in r.stdout
    state = folder / "dry-run-state-of-the-second-robot-kept-beside-its-profile.json"
    r = cli("jog", "RF.2", "--to", "0.1", "--profile", str(profile), "--state", str(state))
    assert r.returncode == 0, r.stderr
    assert r.stdout.rstrip("\n").endswith(f"on dry-run: 12 simulated channels, state in {state}")


# --- stand, home, relax ----------------------------------------------------------------


def _T(x, y, z):
    m = np.eye(4)
    m[:3, 3] = (x, y, z)
    return m


def _Ry(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def _Rx(t):
    c, s = math.cos(t), math.sin(t)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def foot_tip(leg_doc: dict, theta) -> np.ndarray:
    """eq. (2.1) of the thesis, written out as matrices."""
    t1, t2, t3 = theta
    m = (
        _T(*leg_doc["mount"]) @ _Ry(t1) @ _T(0, 0, leg_doc["d1"]) @ _Rx(t2) @ _T(0, 0, leg_doc["d2"])
        @ _Rx(t3) @ _T(leg_doc["d3x"], 0, leg_doc["d3"])
    )
    return (m @ np.array([0, 0, 0, 1.0]))[:3]


def sector_centre(doc: dict, leg: str) -> np.ndarray:
    """C_i on the ground: radius r_off + r_reach/2 on the quadrant's diagonal, the tip d3x beside it."""
    sx, sz = QUADRANT[leg]
    phi = math.atan2(sx, sz)
    r = doc["gait"]["r_off"] + doc["gait"]["r_reach"] / 2
    leg_doc = doc["legs"][leg]
    hx, _, hz = leg_doc["mount"]
    d3x = leg_doc["d3x"]
    return np.array([hx + r * math.sin(phi) + d3x * math.cos(phi), -doc["body"]["height"], hz + r * math.cos(phi) - d3x * math.sin(phi)])


def assert_standing(profile: Path, pulses: dict[int, float], tol_cm: float) -> None:
    """Every foot at its sector centre on the ground, judged from the pulses alone."""
    doc = yaml.safe_load(profile.read_text(encoding="utf-8"))
    for leg in LEGS:
        theta = [OFFSETS[leg][j - 1] + facts(profile, leg, j).q(pulses[facts(profile, leg, j).channel]) for j in (1, 2, 3)]
        sx, sz = QUADRANT[leg]
        assert theta[0] == pytest.approx(math.atan2(sx, sz), abs=tol_cm), leg
        assert theta[2] > 0, f"{leg}: knee-down branch expected"
        assert foot_tip(doc["legs"][leg], theta) == pytest.approx(sector_centre(doc, leg), abs=tol_cm), leg


def home_pulses(profile: Path) -> dict[int, float]:
    return {f.channel: f.us(0.0) for f in all_facts(profile)}


ONE_FRAME_US = 0.5 * 636.62 / 50  # the first move after connecting: 0.5 rad/s, 50 ticks a second


def test_stand_home_and_relax_leave_every_servo_where_expected(bench):
    r = bench.run("stand")
    assert r.returncode == 0, r.stderr
    # the servos come on one at a time, and it says so before the pause instead of going quiet
    assert r.stdout.splitlines()[0] == "powering up 12 servos one at a time (3.0 s)"
    assert r.stdout.splitlines()[1].startswith("stand: all twelve servos in place")
    ch = bench.channels()
    assert sorted(map(int, ch)) == list(range(12))
    assert all(v["position"] == v["target"] for v in ch.values())  # powered up straight at the pose
    assert_standing(bench.profile, {int(k): v["target"] for k, v in ch.items()}, tol_cm=1e-6)

    r = bench.run("home")
    assert r.returncode == 0, r.stderr
    assert flat(r.stdout).startswith("home: all twelve servos in place")  # all on already: nothing to say
    ch = bench.channels()
    for channel, us in home_pulses(bench.profile).items():
        assert ch[str(channel)]["target"] == pytest.approx(us, abs=1e-6), channel
        # streamed there at 0.5 rad/s: the simulated servo is at most one tick behind
        assert abs(ch[str(channel)]["position"] - us) <= ONE_FRAME_US + 1e-6, channel
    # spot checks of the pulses worked by hand: RF.2 1500 + 636.62·0.02, RB.1 1500 − 636.62·0.21
    assert ch["1"]["target"] == pytest.approx(1512.7324)
    assert ch["3"]["target"] == pytest.approx(1366.3098)

    r = bench.run("relax", "rf.femur")
    assert r.returncode == 0, r.stderr
    assert flat(r.stdout).startswith("relaxed RF.2 on dry-run")
    ch = bench.channels()
    assert (ch["1"]["target"], ch["1"]["position"]) == (0.0, None)
    assert all(ch[str(c)]["target"] == pytest.approx(us) for c, us in home_pulses(bench.profile).items() if c != 1)

    r = bench.run("relax")
    assert r.returncode == 0, r.stderr
    assert flat(r.stdout).startswith("relaxed all servos on dry-run")
    assert all((v["target"], v["position"]) == (0.0, None) for v in bench.channels().values())


def test_home_from_all_off_powers_each_servo_straight_to_its_zero(bench):
    r = bench.run("home")
    assert r.returncode == 0, r.stderr
    ch = bench.channels()
    for channel, us in home_pulses(bench.profile).items():
        assert ch[str(channel)]["target"] == pytest.approx(us, abs=1e-6)
        assert ch[str(channel)]["position"] == pytest.approx(us, abs=1e-6)


# --- limit proofs: every path refuses before anything moves ---------------------------


def _at(q: float):
    return ("jog", "RF.2", "--to", repr(q))


LIMIT_PATHS = [
    # name, set-up command, refused command, what the one line says
    ("jog --to past positive", _at(1.0), ("jog", "RF.2", "--to", "1.2"),
     "spidercal: error: RF.2: q +1.2000 rad is past its positive_limit +1.0881 rad; nothing moved"),
    ("jog --to past negative", _at(1.0), ("jog", "RF.2", "--to", "-1.1"),
     "spidercal: error: RF.2: q -1.1000 rad is past its negative_limit -1.0481 rad; nothing moved"),
    ("jog --us past positive", _at(1.0), ("jog", "RF.2", "--us", "800"),
     f"spidercal: error: RF.2: q {-(800 - 1500) / 636.62 + 0.02:+.4f} rad is past its positive_limit +1.0881 rad; nothing moved"),
    ("jog --by past positive", _at(1.0), ("jog", "RF.2", "--by", "0.1"),
     "spidercal: error: RF.2: q +1.1000 rad is past its positive_limit +1.0881 rad; nothing moved"),
    ("jog --by past negative", _at(-1.0), ("jog", "RF.2", "--by", "-0.05"),
     "spidercal: error: RF.2: q -1.0500 rad is past its negative_limit -1.0481 rad; nothing moved"),
    ("record --at past travel", _at(1.0), ("record", "RF.2", "positive-limit", "--at", "1.5"),
     f"spidercal: error: RF.2: {1500 - 636.62 * 1.48:.1f} µs is past the servo's nominal travel; nothing recorded"),
    ("record --at-us past travel", _at(1.0), ("record", "RF.2", "negative-limit", "--at-us", "2400"),
     "spidercal: error: RF.2: 2400.0 µs is past the servo's nominal travel; nothing recorded"),
]


@pytest.mark.parametrize("name, setup, refused, message", LIMIT_PATHS, ids=[p[0] for p in LIMIT_PATHS])
def test_a_target_past_a_limit_moves_nothing(bench, name, setup, refused, message):
    assert RF2_POSITIVE == pytest.approx(1.0881, abs=1e-4) and RF2_NEGATIVE == pytest.approx(-1.0481, abs=1e-4)
    jog_line(bench.run(*setup))
    channels = bench.channels()
    profile = bench.profile.read_bytes()
    r = bench.run(*refused)
    assert r.returncode == 1
    assert one_error_line(r) == message
    assert r.stdout == ""
    assert bench.channels() == channels
    assert bench.profile.read_bytes() == profile
    assert not Path(f"{bench.profile}.bak").exists()


@pytest.mark.parametrize("command", [("jog", "RF.3", "--to", "0.1"), ("jog", "LB.2", "--us", "1500"), ("stand",), ("home",)])
def test_an_invalid_profile_moves_nothing(bench, reference_text, command):
    jog_line(bench.jog("RF.2", "--to", "0.3"))  # a servo already on, with a state file
    # RF.2's positive limit beyond the servo's stop (σ −79.9° against ±72.5°): invalid
    bench.profile.write_text(edit(reference_text, "positive_limit: 0.34pi+0.02", "positive_limit: 0.45pi"), encoding="utf-8")
    state = bench.state.read_bytes()
    r = bench.run(*command)
    assert r.returncode == 1
    first, *rest = r.stderr.splitlines()
    line = line_of(reference_text, "positive_limit: 0.34pi+0.02")
    assert first.startswith(f"spidercal: error: {bench.profile}:{line}: legs.RF.joints[1].positive_limit: RF.2 positive_limit +1.4137 rad")
    assert "past its nominal travel ±72.5°" in first
    assert rest[-1] == f"  nothing moved; run `spidercal validate {bench.profile}`"
    assert "Traceback" not in r.stderr and r.stdout == ""
    assert bench.state.read_bytes() == state  # not even connected


# --- the Maestro emulator on a pty -------------------------------------------------------


@dataclass
class Maestro:
    emulator: MaestroEmulator
    port: str
    rx: list

    def sent(self) -> list[tuple]:
        """Every command the CLI sent since the last call, decoded; a Get Errors of our own
        first makes sure the emulator has read everything before it."""
        import serial

        with serial.Serial(self.port, 115200, timeout=2) as port:
            port.write(bytes((0xA1,)))
            assert len(port.read(2)) == 2, "the emulator did not answer"
        stream = b"".join(bytes.fromhex(line[3:]) for line in list(self.rx))
        self.rx.clear()
        commands = decode_maestro(stream)
        assert commands[-1] == ("get errors",), commands[-1:]
        return commands[:-1]


def decode_maestro(stream: bytes) -> list[tuple]:
    """Compact-protocol bytes → ("set target", ch, µs), ("set multiple targets", first, [µs…]),
    ("set speed", ch, units), ("get position", ch), ("get errors",), …"""
    out: list[tuple] = []
    i = 0

    def value(k: int) -> int:
        return stream[k] | stream[k + 1] << 7

    while i < len(stream):
        cmd = stream[i]
        if cmd == 0x84:
            out.append(("set target", stream[i + 1], value(i + 2) / 4))
            i += 4
        elif cmd in (0x87, 0x89):
            out.append(("set speed" if cmd == 0x87 else "set acceleration", stream[i + 1], value(i + 2)))
            i += 4
        elif cmd == 0x9F:
            n, first = stream[i + 1], stream[i + 2]
            out.append(("set multiple targets", first, [value(i + 3 + 2 * k) / 4 for k in range(n)]))
            i += 3 + 2 * n
        elif cmd == 0x90:
            out.append(("get position", stream[i + 1]))
            i += 2
        elif cmd in (0x93, 0xA1, 0xA2):
            out.append(({0x93: "get moving state", 0xA1: "get errors", 0xA2: "go home"}[cmd],))
            i += 1
        else:
            raise AssertionError(f"byte 0x{cmd:02X} at {i} is not a Maestro command: {stream.hex(' ')}")
    return out


def frames_of(commands: list[tuple]) -> list[dict[int, float]]:
    frames = []
    for c in commands:
        if c[0] == "set target":
            frames.append({c[1]: c[2]})
        elif c[0] == "set multiple targets":
            frames.append({c[1] + k: us for k, us in enumerate(c[2])})
    return frames


def quarter(us: float) -> float:
    return round(us * 4) / 4


@pytest.fixture
def maestro(fake_clock):
    rx: list[str] = []
    # configured like the reference robot's controller (800–2200 µs), factory clamps otherwise;
    # its servos move by the CLI's clock (bytes flow in real time, the waits between frames pass at once)
    emulator = MaestroEmulator(channels=12, min_us=800, max_us=2200, clock=fake_clock.now)
    port, stop = start_pty_thread(emulator, log=lambda text: rx.append(text) if text.startswith("rx ") else None)
    try:
        yield Maestro(emulator, port, rx)
    finally:
        stop()


def maestro_run(bench: Bench, maestro: Maestro, *args: str):
    return bench.cli(*args, "--profile", str(bench.profile), "--backend", "maestro", "--port", maestro.port, env=bench.env())


def test_maestro_jog_streams_targets_that_stay_within_the_limit(bench, maestro):
    f = facts(bench.profile, "RF", 2)
    got = jog_line(maestro_run(bench, maestro, "jog", "RF.2", "--to", "0.5"))
    assert got["on"].startswith(f"Pololu Maestro on {maestro.port}: 12 channels, compact, 115200 baud")
    sent = maestro.sent()
    # the servo was off: one jump straight to its target
    assert frames_of(sent) == [{1: quarter(f.us(0.5))}]

    got = jog_line(maestro_run(bench, maestro, "jog", "RF.2", "--to", "0.34pi+0.02"))  # right onto the limit
    assert (got["q"], got["us"]) == ("+1.0881", "820.0")
    sent = maestro.sent()
    assert sent[0] == ("get errors",) and [c for c in sent[1:13]] == [("get position", ch) for ch in range(12)]
    assert ("set speed", 1, math.floor(0.5 * 636.62 / 25)) in sent  # the controller's own backstop, 0.5 rad/s
    frames = frames_of(sent)
    assert len(frames) > 20 and all(set(fr) == {1} for fr in frames)
    pulses = [fr[1] for fr in frames]
    # direction −1: the positive limit is the lowest pulse this joint may get
    limit_us = quarter(f.us(RF2_POSITIVE))
    assert limit_us == 820.0
    assert min(pulses) >= limit_us and pulses[-1] == limit_us
    assert max(pulses) <= quarter(f.us(0.5))
    steps = np.diff([quarter(f.us(0.5))] + pulses)
    assert np.all(steps <= 0) and np.all(-steps <= ONE_FRAME_US + 0.25)  # one way, within the slew limit
    assert maestro.emulator.target_us(1) == 820.0


@pytest.mark.parametrize("refused", [("--to", "1.2"), ("--us", "800"), ("--by", "0.7")])
def test_maestro_refused_jog_sends_no_target(bench, maestro, refused):
    f = facts(bench.profile, "RF", 2)
    jog_line(maestro_run(bench, maestro, "jog", "RF.2", "--to", "0.5"))
    maestro.sent()
    r = maestro_run(bench, maestro, "jog", "RF.2", *refused)
    assert r.returncode == 1
    assert "RF.2: q " in one_error_line(r) and "past its positive_limit +1.0881 rad; nothing moved" in r.stderr
    sent = maestro.sent()
    assert sent == [("get errors",)] + [("get position", ch) for ch in range(12)]
    assert maestro.emulator.target_us(1) == quarter(f.us(0.5))


def test_maestro_home_then_stand_sends_multiple_targets_within_every_limit(bench, maestro):
    r = maestro_run(bench, maestro, "home")
    assert r.returncode == 0, r.stderr
    sent = maestro.sent()
    # twelve servos off: each powered up on its own, straight at its zero
    home = {c: quarter(us) for c, us in home_pulses(bench.profile).items()}
    assert frames_of(sent) == [{c: home[c]} for c in range(12)]

    r = maestro_run(bench, maestro, "stand")
    assert r.returncode == 0, r.stderr
    frames = frames_of(maestro.sent())
    assert len(frames) > 5 and all(sorted(fr) == list(range(12)) for fr in frames)  # Set Multiple Targets, 12 from 0
    for f in all_facts(bench.profile):
        lo, hi = f.limits()
        bound = sorted((quarter(f.us(lo)), quarter(f.us(hi))))
        assert all(bound[0] <= fr[f.channel] <= bound[1] for fr in frames), f.name
        assert all(abs(b[f.channel] - a[f.channel]) <= ONE_FRAME_US + 0.25 for a, b in zip([home] + frames, frames)), f.name
    assert_standing(bench.profile, frames[-1], tol_cm=0.02)  # quarter-µs targets: a few µm off
    assert all(maestro.emulator.target_us(c) == frames[-1][c] for c in range(12))
