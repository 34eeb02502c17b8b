"""The live jog view's typed keys: ``=`` a target, ``S`` save as — driven on a pty by key
presses, as tests/cli/test_jog_view.py drives the rest of the view.

RF.2 (channel 1) of the reference profile: direction −1, assembly_offset 0.02,
µs = 1500 + 636.62 · (−1) · (q − 0.02); nominal travel 145° (±72.5° of σ); the
profile's controller gives 800–2200 µs.
"""

from __future__ import annotations

import math
from pathlib import Path

import pytest
import yaml

from spidercal.cli.jog_view import KEYS_HELP, parse_target, save_as_target
from spidercal.errors import BadInput
from spidercal.profile import read_profile

from .test_jog_view import channel, live, rf2_us, robot, state  # noqa: F401 - the fixtures and helpers of the view's tests


def type_in(view, text: str) -> None:
    """Type ``text`` one key at a time, each echoed on the typing line before the next."""
    typed = ""
    for ch in text:
        typed += ch
        view.press(ch, f"{typed}▏")


def test_typed_targets_go_through_the_same_gate_as_a_nudge(live, robot, state):
    before = robot.read_bytes()
    view = live()
    view.wait_for("position off (pulses off)", "= target S save as")
    view.press("=", "target for RF.2: type 0.3, 12deg, 0.2rad, 0.1pi or 1500us, enter sets it, esc cancels", "= target ▏")
    type_in(view, "0.3")
    view.press("\r", "q +0.3000 rad", f"RF.2 to q +0.3000 rad ({rf2_us(0.3):.1f} µs), typed 0.3", absent=("▏",))
    view.press("=", "= target ▏")
    type_in(view, "12deg")
    view.press("\r", f"q {math.radians(12):+.4f} rad", "typed 12deg")
    view.press("=")
    type_in(view, "1500us")
    view.press("\r", "q +0.0200 rad", "1500.0 µs", "typed 1500us")
    view.press("=")
    type_in(view, "0.55")
    view.press("\x7f", "0.5▏")  # backspace
    view.press("\r", "q +0.5000 rad", "typed 0.5")
    view.press("=")
    type_in(view, "0.2rad")
    view.press("\r", "q +0.2000 rad", "typed 0.2rad")

    # refused: past the servo's nominal travel, outside the controller's pulses, not a value
    view.press("=")
    type_in(view, "1.4")
    view.press("\r", "RF.2: q +1.4000 rad puts the servo at σ -79.1°, past its nominal travel ±72.5° (the mechanical stop); "
               "nothing moved", "q +0.2000 rad")
    view.press("=")
    type_in(view, "2300us")
    view.press("\r", "RF.2: q -1.2366 rad needs a 2300 µs pulse, outside the controller's 800–2200 µs; nothing moved",
               "q +0.2000 rad")
    view.press("=")
    type_in(view, "12cm")
    view.press("\r", "not moved: target: '12cm' is a length, expected an angle", "q +0.2000 rad")
    view.press("=")
    view.press("\r", "not moved: no target typed", "q +0.2000 rad")

    # while typing, q is a letter, not quit; esc leaves the value unsent
    view.press("=")
    type_in(view, "0q")
    view.press("\x1b", "target cancelled", "q +0.2000 rad", absent=("▏",))
    # a typed target may pass a recorded limit, as a nudge may (that is how a limit is found)
    view.press("=")
    type_in(view, "1.1")
    view.press("\r", "q +1.1000 rad", "PAST POSITIVE LIMIT")
    view.press("q")
    assert view.exit_code() == 0
    assert robot.read_bytes() == before
    ch = channel(state, 1)
    assert ch["target"] == pytest.approx(rf2_us(1.1), abs=1e-6)
    # paced like a nudge: the controller's speed backstop is the slew limit, 1 rad/s
    assert ch["speed"] == pytest.approx(1.0 * 636.62)


def test_save_as_writes_a_new_profile_and_leaves_the_original(live, robot, tmp_path):
    original = robot.read_bytes()
    view = live(cwd=tmp_path)
    view.wait_for("position off (pulses off)")
    view.press("0", "q +0.0000 rad")
    view.press("l", "q +0.0100 rad")
    view.press("z", "unsaved 1 record(s)")
    view.press("S", "save as: type a name for the new profile (NAME or NAME.yaml), enter saves, esc cancels", "save as ▏")
    view.press("\r", "not saved: type a name for the new profile (e.g. myspider), then enter", "unsaved 1 record(s)")
    view.press("S")
    type_in(view, "nowhere/mine")
    view.press("\r", "not saved: save as: nowhere does not exist (make it first, or write somewhere else)", "unsaved 1 record(s)")
    view.press("S")
    type_in(view, "mine")
    view.press("\r", "saved 1 record as a new profile mine.yaml (the original is as it was); s now saves to mine.yaml",
               "unsaved none")
    mine = tmp_path / "mine.yaml"
    assert robot.read_bytes() == original and not Path(f"{robot}.bak").exists()
    p = read_profile(mine)
    assert p.name == "mine"
    assert float(p.joint("RF", 2).assembly_offset) == pytest.approx(0.01)
    assert [e.what for e in p.history] == ["legs.RF.joints[1].assembly_offset", "legs.RF.joints[1].positive_limit", "name"]
    assert p.history[-1].old == "komaromi-2022" and f"from komaromi-2022 ({robot})" in p.history[-1].note

    # later saves go to the new file, in place, with its backup
    view.press("d", "recorded RF.2 direction: -1 → 1", "unsaved 1 record(s)")
    view.press("s", "saved 1 record to mine.yaml (backup: mine.yaml.bak)", "unsaved none")
    assert yaml.safe_load(mine.read_text(encoding="utf-8"))["legs"]["RF"]["joints"][1]["direction"] == 1
    assert robot.read_bytes() == original
    # a name that is taken is refused, nothing overwritten
    saved = mine.read_bytes()
    view.press("S")
    type_in(view, "mine.yaml")
    view.press("\r", "not saved: mine.yaml already exists; S again and type another name")
    view.press("S")
    view.press("\x1b", "save as cancelled")
    view.press("q")
    assert view.exit_code() == 0
    assert mine.read_bytes() == saved


def test_the_keys_are_listed_in_the_view_and_in_jog_help(live, cli):
    view = live()
    view.wait_for("position off (pulses off)")
    view.press("?", "= type a target, enter sets it (0.3, 12deg, 0.2rad, 1500us; esc cancels)",
               "S save as a new profile (type its name)")
    view.press("q")
    assert view.exit_code() == 0
    assert "S save as" in KEYS_HELP and "= type a target" in KEYS_HELP

    r = cli("jog", "--help")
    assert r.returncode == 0
    block = r.stdout.split("Keys in the live view:")[1].split("Arguments")[0]
    keys = [line.strip().split("  ")[0] for line in block.splitlines() if line.startswith("    ") and line.strip()]
    assert keys == ["←/→", "↑/↓", "0", "c", "= VALUE enter", "z", "[", "d", "u", "Tab", "space", "s", "S NAME enter", "?", "q"]


def test_typed_values_and_names():
    assert parse_target("0.3") == ("q", 0.3)
    assert parse_target(" 12deg ") == ("q", pytest.approx(math.radians(12)))
    assert parse_target("0.1pi") == ("q", pytest.approx(0.1 * math.pi))
    assert parse_target("1500us") == ("us", 1500.0) == parse_target("1500 µs")
    for bad in ("", "us", "-5us", "nanus", "abc", "12cm"):
        with pytest.raises(BadInput):
            parse_target(bad)
    # an angle that is not one says what the view takes, pulses included
    with pytest.raises(BadInput, match=r"\(type e\.g\. .*1500us.*; a plain number is in rad\)$"):
        parse_target("12cm")
    assert save_as_target("mine") == Path("mine.yaml")
    assert save_as_target("robots/mine.yml") == Path("robots/mine.yml")
    for bad in ("", "   ", ".yaml"):
        with pytest.raises(BadInput):
            save_as_target(bad)
