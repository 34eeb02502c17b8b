"""The live jog view, driven in a real pseudo-terminal as a person would drive it.

``spidercal jog RF.2`` runs with the pty as its controlling terminal (a 40×160
window, TERM=xterm-256color); keys go in one at a time and after each the test
waits — polling with a deadline, never sleeping blindly — until a *complete*
redraw made after that key shows what a person would expect to see. Every test
works on a copy of the reference profile and its own dry-run state file.
"""

from __future__ import annotations

import fcntl
import json
import os
import re
import select
import shutil
import signal
import struct
import subprocess
import sys
import termios
import time
from pathlib import Path

import pytest
import yaml

import spidercal
from spidercal.profile import bundled_dir, read_profile

from ..conftest import edit

ROWS, COLS = 40, 160
WAIT = 10.0  # s: the most any one screen may take to appear

# Start the CLI as a shell would: a session of its own with the pty as controlling
# terminal, so that Ctrl-C reaches it as SIGINT from the terminal driver. A small
# launcher is the session leader, not the CLI: when a session leader exits, the
# kernel hangs the terminal up and throws away output not yet read (the last lines
# the CLI printed). The launcher reports the exit code after everything the CLI
# wrote, and waits for a newline from the test, which has read it all by then.
LAUNCH = """
import fcntl, signal, subprocess, sys, termios
fcntl.ioctl(0, termios.TIOCSCTTY, 0)
signal.signal(signal.SIGINT, lambda *_: None)  # Ctrl-C is for the CLI, not for the launcher
rc = subprocess.call([sys.executable, "-m", "spidercal", *sys.argv[1:]])
sys.stdout.write(f"\\n<<exited {rc}>>\\n")
sys.stdout.flush()
sys.stdin.readline()
"""
_EXITED = re.compile(r"<<exited (-?\d+)>>")

_ANSI = re.compile(r"\x1b\[[0-?]*[ -/]*[@-~]|\x1b\][^\x07\x1b]*(?:\x07|\x1b\\)|\x1b[()][0-9A-Za-z]|\x1b[=>78]")
_FRAME = re.compile(r"╭[^╭]*?╯")


def plain(raw: bytes) -> str:
    return _ANSI.sub("", raw.decode("utf-8", "replace")).replace("\r", "")


def flat(text: str) -> str:
    """A panel's text with the box and the padding gone: one space between words."""
    return " ".join(text.replace("│", " ").split())


class LiveJog:
    """The CLI on a pty: press keys, wait for screens, collect everything it wrote."""

    def __init__(self, args: list[str], env: dict, cwd: Path | None = None):
        self.master, slave = os.openpty()
        fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", ROWS, COLS, 0, 0))
        full_env = {k: v for k, v in os.environ.items() if k not in ("COLUMNS", "LINES", "SPIDERCAL_DEBUG")}
        full_env.update({"TERM": "xterm-256color", "SPIDERCAL_STATE": ""})
        full_env.update(env)
        try:
            self.proc = subprocess.Popen(
                [sys.executable, "-c", LAUNCH, *args],
                stdin=slave, stdout=slave, stderr=slave, env=full_env, cwd=cwd, start_new_session=True,
            )
        finally:
            os.close(slave)
        self.raw = bytearray()
        self.mark = 0
        self.eof = False

    # --- reading -----------------------------------------------------------
    def _pump(self, timeout: float) -> None:
        if self.eof:
            time.sleep(min(timeout, 0.01))
            return
        ready, _, _ = select.select([self.master], [], [], timeout)
        if ready:
            try:
                data = os.read(self.master, 65536)
            except OSError:  # EIO: the child closed the terminal
                data = b""
            if data:
                self.raw += data
            else:
                self.eof = True

    def screen(self) -> str | None:
        """The last complete panel drawn since the last key, flattened; None if none yet."""
        frames = _FRAME.findall(plain(bytes(self.raw[self.mark :])))
        return flat(frames[-1]) if frames else None

    def wait_for(self, *expected: str, absent: tuple[str, ...] = (), pattern: str | None = None) -> str:
        deadline = time.monotonic() + WAIT
        while True:
            shown = self.screen()
            if (
                shown is not None
                and all(e in shown for e in expected)
                and not any(a in shown for a in absent)
                and (pattern is None or re.search(pattern, shown))
            ):
                return shown
            if time.monotonic() > deadline or (self.eof and self.proc.poll() is not None):
                raise AssertionError(
                    f"screen never showed {expected} (without {absent}, pattern {pattern!r}); last screen:\n{shown}\n"
                    f"output since the key:\n{plain(bytes(self.raw[self.mark:]))[-3000:]}"
                )
            self._pump(0.05)

    # --- keys ----------------------------------------------------------------
    def press(self, key: str, *expected: str, absent: tuple[str, ...] = (), pattern: str | None = None) -> str:
        self.mark = len(self.raw)
        os.write(self.master, key.encode())
        return self.wait_for(*expected, absent=absent, pattern=pattern)

    def exit_code(self) -> int:
        """Wait for the CLI to exit; its exit code."""
        deadline = time.monotonic() + WAIT
        while not (m := _EXITED.search(plain(bytes(self.raw[self.mark :])))):
            if time.monotonic() > deadline or self.eof:
                raise AssertionError(f"the view did not exit; output:\n{plain(bytes(self.raw))[-3000:]}")
            self._pump(0.05)
        os.write(self.master, b"\n")  # everything is read: the launcher may go
        self.proc.wait(WAIT)
        return int(m.group(1))

    def after_exit(self) -> str:
        """What the CLI printed after its last screen."""
        text = plain(bytes(self.raw[self.mark :]))
        text = text[: _EXITED.search(text).start()]
        return text[text.rfind("╯") + 1 :]

    def close(self) -> None:
        if self.proc.poll() is None:
            os.killpg(self.proc.pid, signal.SIGKILL)  # the launcher's session: it and the CLI
            self.proc.wait(5)
        os.close(self.master)


@pytest.fixture
def robot(tmp_path, reference_text):
    path = tmp_path / "robot.yaml"
    path.write_text(reference_text, encoding="utf-8")
    return path


@pytest.fixture
def state(tmp_path):
    return tmp_path / "dry-run.json"


@pytest.fixture
def live(tmp_path, robot, state):
    """Start the live view on RF.2 (or other arguments); killed whatever happens."""
    started: list[LiveJog] = []
    xdg = tmp_path / "xdg-state"

    def start(*args: str, servo: str = "RF.2", profile: Path | None = robot, cwd: Path | None = None, env: dict | None = None):
        argv = ["jog", servo, *(["--profile", str(profile)] if profile else []), "--state", str(state), *args]
        view = LiveJog(argv, {"XDG_STATE_HOME": str(xdg), **(env or {})}, cwd)
        started.append(view)
        return view

    yield start
    for view in started:
        view.close()
    assert not xdg.exists(), "the view wrote the default dry-run state instead of the test's"


def channel(state: Path, ch: int) -> dict:
    doc = json.loads(state.read_text(encoding="utf-8"))
    assert doc["spidercal_dry_run"] == 1
    return doc["channels"][str(ch)]


# RF.2 (channel 1): direction −1, assembly_offset 0.02, pulses 1500 + 636.62·σ
def rf2_us(q: float, assembly: float = 0.02, direction: int = -1) -> float:
    return 1500 + 636.62 * direction * (q - assembly)


def test_nudge_step_switch_help_and_relax(live, robot, state):
    before = robot.read_bytes()
    view = live()
    view.wait_for("RF.2 hip pitch (femur) channel 1 step 0.01 rad slew 1 rad/s", "position off (pulses off)",
                  "negative -1.0481 positive +1.0881 rad", "direction -1 assembly_offset +0.0200 rad", "unsaved none",
                  f"state in {state}")
    view.press("0", "q +0.0000 rad", "σ +0.0200 rad", f"{rf2_us(0):.1f} µs")
    view.press("l", "q +0.0100 rad", f"{rf2_us(0.01):.1f} µs")
    view.press("l", "q +0.0200 rad", "1500.0 µs")
    view.press("h", "q +0.0100 rad")
    view.press("\x1b[C", "q +0.0200 rad")  # →
    view.press("\x1b[D", "q +0.0100 rad")  # ←
    view.press("k", "step 0.1 rad", "q +0.0100 rad")
    view.press("l", "q +0.1100 rad")
    view.press("\x1b[A", "step 0.1 rad")  # ↑ at the largest step stays there …
    view.press("l", "q +0.2100 rad")  # … so the next nudge is 0.1, not 1
    view.press("j", "step 0.01 rad")
    view.press("\x1b[B", "step 0.001 rad")  # ↓
    view.press("j", "step 0.001 rad")  # the smallest step
    view.press("\x1b[D", "q +0.2090 rad", f"{rf2_us(0.209):.1f} µs")
    view.press("\x1b[A", "step 0.01 rad")
    view.press("c", "q +0.0200 rad", "σ", "1500.0 µs")  # the servo's pulse centre
    shown = view.press("?", "Tab / Shift-Tab next / previous servo", "u undo last record")
    assert "0 zero c centre" not in shown
    view.press("?", "0 zero c centre z [ ] d record s save u undo ? help q quit", absent=("Tab / Shift-Tab",))
    view.press("\t", "RF.3 knee (tibia) channel 2", "now jogging RF.3", "position off (pulses off)",
               "direction +1 assembly_offset -0.1000 rad")
    view.press("\x1b[Z", "RF.2 hip pitch (femur) channel 1", "now jogging RF.2", "q +0.0200 rad")
    view.press("\x1b[Z", "RF.1 hip yaw (coxa) channel 0", "now jogging RF.1")
    view.press("\x1b[Z", "LB.3 knee (tibia) channel 11", "now jogging LB.3")  # wraps around
    view.press("\t", "now jogging RF.1")
    view.press("\t", "now jogging RF.2", "q +0.0200 rad")
    view.press(" ", "RF.2 relaxed (pulses off)", "position off (pulses off): 0 or c powers it")
    view.press("l", "RF.2 is off: press 0 (joint zero) or c (servo centre) to power it", "position off (pulses off)")
    view.press("q")
    assert view.exit_code() == 0
    assert "unsaved" not in view.after_exit()
    assert robot.read_bytes() == before and not Path(f"{robot}.bak").exists()
    ch = channel(state, 1)
    assert (ch["target"], ch["position"]) == (0.0, None)  # relaxed: pulses off


def test_the_view_starts_where_the_servo_is_and_shows_its_limits(cli, live, robot, state, tmp_path):
    r = cli("jog", "RF.2", "--to", "0.3", "--profile", str(robot), "--state", str(state),
            env={"SPIDERCAL_STATE": "", "XDG_STATE_HOME": str(tmp_path / "xdg-state")})
    assert r.returncode == 0, r.stderr
    before = robot.read_bytes()
    view = live()
    view.wait_for("q +0.3000 rad", f"{rf2_us(0.3):.1f} µs", absent=("LIMIT",))
    view.press("k", "step 0.1 rad")
    view.press("[", "RF.2: q +0.3000 rad is not below the joint's zero, and a negative limit must lie below it; nothing recorded", "unsaved none")
    view.press("]", "recorded RF.2 positive_limit: 0.34pi+0.02 → 0.3 (unsaved: s saves)", "positive +0.3000 rad", "AT POSITIVE LIMIT",
               "unsaved 1 record(s): RF.2 positive_limit: 0.34pi+0.02 → 0.3")
    # while the view is open a servo may go past a recorded limit: that is how one is found
    view.press("l", "q +0.4000 rad", "PAST POSITIVE LIMIT")
    view.press("h", "q +0.3000 rad", "AT POSITIVE LIMIT")
    view.press("h", "q +0.2000 rad", absent=("LIMIT",))
    view.press("u", "undone: RF.2 positive_limit: 0.34pi+0.02 → 0.3", "positive +1.0881 rad", "unsaved none")
    view.press("0", "q +0.0000 rad")
    view.press("h", "q -0.1000 rad")
    view.press("[", "recorded RF.2 negative_limit: (default) → -0.1", "negative -0.1000 positive +1.0881", "AT NEGATIVE LIMIT",
               "unsaved 1 record(s): RF.2 negative_limit: (default) → -0.1")
    view.press("h", "q -0.2000 rad", "PAST NEGATIVE LIMIT")
    view.press("q", "1 unsaved record(s): q again drops them, s saves")
    view.press("q")
    assert view.exit_code() == 0
    assert "1 unsaved record(s) dropped, not written:" in view.after_exit()
    assert robot.read_bytes() == before and not Path(f"{robot}.bak").exists()
    assert channel(state, 1)["target"] == pytest.approx(rf2_us(-0.2), abs=1e-6)  # held where it was left


def test_a_nudge_never_passes_the_servos_nominal_travel(live, tmp_path, reference_text, state):
    # a controller configured for 500–2500 µs, so that the servo's stop is what stops the nudge
    text = edit(edit(reference_text, "min_us: 800", "min_us: 500"), "max_us: 2200", "max_us: 2500")
    robot = tmp_path / "wide.yaml"
    robot.write_text(text, encoding="utf-8")
    view = live(profile=robot)
    view.wait_for("position off (pulses off)")
    view.press("c", "q +0.0200 rad", "1500.0 µs")
    view.press("k", "step 0.1 rad")
    for n in range(1, 13):
        view.press("l", f"q {0.02 + 0.1 * n:+.4f} rad")
    shown = view.screen()
    assert "PAST POSITIVE LIMIT" in shown and f"{rf2_us(1.22):.1f} µs" in shown  # σ −1.20 rad: 69° of the 72.5°
    view.press("l", "RF.2: q +1.3200 rad puts the servo at σ -74.5°, past its nominal travel ±72.5° (the mechanical stop); nothing moved",
               "q +1.2200 rad")
    view.press("q")
    assert view.exit_code() == 0
    assert channel(state, 1)["target"] == pytest.approx(rf2_us(1.22), abs=1e-6)


def test_record_undo_save_and_quit_with_unsaved_records(live, robot, state):
    original = robot.read_bytes()
    view = live()
    view.wait_for("position off (pulses off)")
    view.press("0", "q +0.0000 rad")
    for n in range(1, 6):
        view.press("l", f"q +{0.01 * n:.4f} rad")
    # zero here: this pulse becomes q = 0, assembly_offset = −direction·σ = −(−1)·(−0.03); the
    # explicit positive limit moves with it, 0.05 rad in q, to stay on the same pulse
    moved = "positive_limit: 0.34pi+0.02 → 0.34pi-0.03 (shifted -0.0500 rad with the zero (the same pulse on the robot))"
    view.press("z", f"recorded RF.2 assembly_offset: 0.02 → -0.03; {moved} (unsaved: s saves)", "assembly_offset -0.0300 rad",
               f"{rf2_us(0.05):.1f} µs", "unsaved 1 record(s): RF.2 assembly_offset: 0.02 → -0.03", "positive +1.0381",
               pattern=r"q [+-]0\.0000 rad")
    # flip the direction: the pulse stays, so q is read anew: −(1480.9 − 1500)/636.62 … with direction +1
    view.press("d", "recorded RF.2 direction: -1 → 1", "direction +1", "unsaved 2 record(s)", "q -0.0600 rad")
    view.press("u", "undone: RF.2 direction: -1 → 1", "direction -1", "unsaved 1 record(s)", pattern=r"q [+-]0\.0000 rad")
    assert robot.read_bytes() == original  # nothing written before s
    view.press("s", "saved 1 record to", "(backup: robot.yaml.bak)", "unsaved none")

    saved = robot.read_bytes()
    assert Path(f"{robot}.bak").read_bytes() == original
    doc = yaml.safe_load(saved)
    rf2 = doc["legs"]["RF"]["joints"][1]
    assert (rf2["assembly_offset"], rf2["direction"]) == (-0.03, -1)
    entry, limit = doc["history"]  # the undone direction left no trace
    assert (entry["what"], entry["old"], entry["new"], entry["note"]) == (
        "legs.RF.joints[1].assembly_offset", 0.02, -0.03, "spidercal jog RF.2: zero")
    assert (limit["what"], limit["old"], limit["new"]) == ("legs.RF.joints[1].positive_limit", "0.34pi+0.02", "0.34pi-0.03")
    assert float(read_profile(robot).joint("RF", 2).assembly_offset) == -0.03

    view.press("u", "nothing to undo")
    view.press("]", "is not above the joint's zero")
    view.press("l", "q +0.0100 rad")
    view.press("l", "q +0.0200 rad")
    view.press("]", "recorded RF.2 positive_limit: 0.34pi-0.03 → 0.02", "AT POSITIVE LIMIT",
               "unsaved 1 record(s): RF.2 positive_limit: 0.34pi-0.03 → 0.02")
    view.press("q", "1 unsaved record(s): q again drops them, s saves", "unsaved 1 record(s)")
    view.press("q")
    assert view.exit_code() == 0
    out = flat(view.after_exit())
    assert "1 unsaved record(s) dropped, not written: RF.2 positive_limit: 0.34pi-0.03 → 0.02" in out
    assert robot.read_bytes() == saved
    assert channel(state, 1)["target"] == pytest.approx(rf2_us(0.02, assembly=-0.03), abs=1e-6)


def test_save_refuses_when_the_file_changed_on_disk(live, robot):
    view = live()
    view.wait_for("position off (pulses off)")
    view.press("0", "q +0.0000 rad")
    view.press("d", "recorded RF.2 direction: -1 → 1", "unsaved 1 record(s)")
    edited = robot.read_bytes() + b"# a note someone added meanwhile\n"
    robot.write_bytes(edited)
    view.press("s", "changed on disk since it was read; not overwriting it", "unsaved 1 record(s)")
    view.press("q", "q again drops them")
    view.press("q")
    assert view.exit_code() == 0
    assert robot.read_bytes() == edited and not Path(f"{robot}.bak").exists()


def test_ctrl_c_stops_at_once_and_leaves_the_servo_held(live, robot, state):
    # Ctrl-C only once the view is in its key loop (a key's redraw seen): an interrupt during
    # the very first draw, inside rich's Live start, leaves stdout/stderr redirected by rich
    # and the last lines are lost — a narrow window, not what this test is about
    before = robot.read_bytes()
    view = live()
    view.wait_for("position off (pulses off)")
    view.press("0", "q +0.0000 rad")
    view.press("l", "q +0.0100 rad")
    view.press("z", "unsaved 1 record(s)")
    view.mark = len(view.raw)
    os.write(view.master, b"\x03")
    assert view.exit_code() == 130
    out = flat(view.after_exit())
    assert "1 unsaved record(s) dropped, not written: RF.2 assembly_offset: 0.02 → 0.01" in out
    # regression (at c07bec7 typer's silent Exit(130) swallowed main()'s line)
    assert out.endswith("spidercal: interrupted (any servos that were moving hold where they are, powered; "
                        "`spidercal relax` turns them off)")
    assert "Traceback" not in out
    assert robot.read_bytes() == before
    ch = channel(state, 1)
    assert ch["target"] == pytest.approx(rf2_us(0.01), abs=1e-6) and ch["position"] is not None  # still powered


def test_without_a_terminal_jog_needs_a_target(cli, robot, state, tmp_path):
    r = cli("jog", "RF.2", "--profile", str(robot), "--state", str(state), input="",
            env={"SPIDERCAL_STATE": "", "XDG_STATE_HOME": str(tmp_path / "xdg")})
    assert r.returncode == 2
    assert r.stderr == "spidercal: error: jog: the live view needs a terminal; give --to, --by or --us to move without one\n"
    assert r.stdout == ""
    assert not state.exists() and not (tmp_path / "xdg").exists()  # never connected


def test_save_in_the_view_refuses_the_bundled_profile(live, tmp_path):
    """Regression (bug at c07bec7): the view's `s` saved without the bundled-profile check that
    `record` makes, so `spidercal jog RF.2` (default profile), `0 l z s` overwrote the bundled file."""
    # a copy of the package, so that the bundled profile this may overwrite is a copy too
    src = tmp_path / "src"
    package = Path(spidercal.__file__).resolve().parent
    shutil.copytree(package, src / "spidercal", ignore=shutil.ignore_patterns("__pycache__"))
    bundled = bundled_dir().resolve()
    if package not in bundled.parents:
        shutil.copytree(bundled, src / bundled.name)
    target = src / bundled.relative_to(package.parent) / "komaromi-2022.yaml"
    before = target.read_bytes()

    view = live(profile=None, cwd=src, env={"PYTHONPATH": str(src)})  # no --profile: the bundled default
    view.wait_for("position off (pulses off)")
    view.press("0", "q +0.0000 rad")
    view.press("l", "q +0.0100 rad")
    shown = view.press("z", "unsaved 1 record(s)")
    assert "recorded RF.2 assembly_offset: 0.02 → 0.01" in shown
    shown = view.press("s", "unsaved")
    assert target.read_bytes() == before, f"the bundled profile was overwritten; the view says: {shown}"
    assert not Path(f"{target}.bak").exists()
    assert "komaromi-2022 is a bundled profile and is never written: s again saves the 1 record as a new " \
           "profile komaromi-2022.yaml" in shown
    view.press("l", "not saved: the records stay unsaved", "unsaved 1 record(s)")  # any other key: not now
    view.press("s", "s again saves")
    shown = view.press("s", "saved 1 record as a new profile komaromi-2022.yaml", "unsaved none")
    assert target.read_bytes() == before
    mine = read_profile(src / "komaromi-2022.yaml")  # in the folder the view ran in
    assert float(mine.joint("RF", 2).assembly_offset) == 0.01
    assert [e.what for e in mine.history][-2:] == ["legs.RF.joints[1].assembly_offset", "legs.RF.joints[1].positive_limit"]


def test_the_view_shows_a_clamped_pulse_and_will_not_record_it(live, robot):
    # a Maestro at its factory channel range, 992–2000 µs: RF.2 (direction −1) reaches
    # below 992 µs from q ≈ +0.82 rad (990.7 µs), well within its limits
    from spidercal.backends.emulators import MaestroEmulator, start_pty_thread

    before = robot.read_bytes()
    port, stop = start_pty_thread(MaestroEmulator(channels=12, min_us=992, max_us=2000))
    try:
        view = live("--backend", "maestro", "--port", port)
        view.wait_for("RF.2 hip pitch (femur)", "position off (pulses off)")
        view.press("c", "q +0.0200 rad", "1500.0 µs", absent=("NOT THERE",))
        view.press("k", "step 0.1 rad")
        for k in range(1, 8):
            view.press("l", f"q {0.02 + 0.1 * k:+.4f} rad", absent=("NOT THERE",))
        shown = view.press("l", "q +0.8200 rad", "NOT THERE: RF.2: sent 990.7 µs, the controller holds 992.0 µs: it stopped short")
        assert "widen them in Maestro Control Center" in shown
        view.press("]", "not recorded: RF.2: sent 990.7 µs, the controller holds 992.0 µs", "unsaved none")
        view.press("h", "q +0.7200 rad", absent=("NOT THERE",))  # back within the controller's range
        view.press("q")
        assert view.exit_code() == 0
    finally:
        stop()
    assert robot.read_bytes() == before
