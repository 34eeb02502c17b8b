"""calibrate's step machine, driven directly: :class:`spidercal.calibration.CalibrationPass`
on the dry-run backend, answered by scripted callbacks — no CLI, no terminal."""

from __future__ import annotations

import json
import math

import pytest

from spidercal.backends import backend_for
from spidercal.calibration import CalibrationPass, PassCallbacks, progress_path
from spidercal.errors import BadInput, Refused
from spidercal.kinematics import servo_chain
from spidercal.profile import read_profile
from spidercal.rig import Rig
from spidercal.units import ANGLE, ExpressionError, parse_quantity


class Script:
    """Answers in order; when they run out, the person has gone (EOFError, as at the end of stdin)."""

    def __init__(self, answers):
        self.answers = list(answers)
        self.questions: list[str] = []
        self.said: list[tuple[str, str | None]] = []
        self.shown: list[list[tuple[str, str, str]]] = []

    def _next(self, question: str) -> str:
        self.questions.append(question)
        if not self.answers:
            raise EOFError
        return self.answers.pop(0)

    def ask(self, question: str) -> str:
        return self._next(question)

    def confirm(self, question: str) -> bool:
        answer = self._next(question)
        assert answer in ("y", "n"), f"the script answers {answer!r} to a yes/no question: {question}"
        return answer == "y"

    def say(self, text: str, style: str | None = None) -> None:
        self.said.append((text, style))

    @staticmethod
    def parse_angle(text: str) -> float:
        try:
            return parse_quantity(text, ANGLE)
        except ExpressionError as exc:
            raise BadInput(f"move: {exc}") from None

    def callbacks(self) -> PassCallbacks:
        return PassCallbacks(self.ask, self.confirm, self.say, self.parse_angle, self.shown.append)

    def warnings(self) -> list[str]:
        return [text for text, style in self.said if style == "yellow"]


@pytest.fixture
def robot(tmp_path, reference_text):
    path = tmp_path / "robot.yaml"
    path.write_text(reference_text.replace("name: komaromi-2022", "name: robot"))
    return path


def run_pass(path, answers, order, state, restart=False):
    script = Script(answers)
    p = read_profile(path)
    calibration = CalibrationPass(p, script.callbacks(), restart=restart, speed=6.0)
    rig = Rig(p, backend_for("dry-run", p, state=str(state)), realtime=False)
    return calibration.run(rig, order), script, calibration


def test_a_pass_records_what_was_jogged_and_saves_once(robot, tmp_path):
    original = robot.read_bytes()
    before = read_profile(robot)
    answers = [
        # RF.1: "did it move?" no; channel 4 is RB.2's: swap; then it moves; it turned the wrong way
        "n", "4", "y", "y", "n",
        # zero: a move that is no angle, one past the servo's stop (both refused, the pass goes on), then +0.03
        "two", "=3", "+0.03", "",
        # negative limit: a q above the zero is refused as a negative limit; then -0.5
        "=0.2", "", "=-0.5", "",
        # positive limit: kept as it is
        "k",
        # RF.2: fine, limits at ±0.4
        "y", "y", "", "=-0.4", "", "=0.4", "",
        # the save
        "y",
    ]
    result, script, calibration = run_pass(robot, answers, [("RF", 1), ("RF", 2)], tmp_path / "st.json")
    assert result.outcome == "saved" and not script.answers
    after = read_profile(robot)
    assert result.profile.digest == after.digest
    rf1, rf2 = after.joint("RF", 1), after.joint("RF", 2)
    assert (rf1.channel, after.joint("RB", 2).channel) == (4, 0)
    assert rf1.direction == -before.joint("RF", 1).direction
    assert float(rf1.assembly_offset) == pytest.approx(-0.03, abs=1e-12)
    assert float(rf1.negative_limit) == -0.5
    # kept, but mirrored with the direction and shifted with the zero: still the pulse of
    # the old negative limit, where the joint stopped on the robot
    assert float(rf1.positive_limit) == pytest.approx(math.pi / 4 - 0.03, abs=1e-9)
    assert servo_chain(after, "RF", 1).us(float(rf1.positive_limit)) == pytest.approx(
        servo_chain(before, "RF", 1).us(float(before.joint("RF", 1).negative_limit)), abs=1e-6)
    assert (rf2.negative_limit, rf2.positive_limit, rf2.direction) == (-0.4, 0.4, before.joint("RF", 2).direction)
    # what was refused was said, and the pass went on
    warned = script.warnings()
    assert any(w.startswith("  move:") and "two" in w for w in warned), warned
    assert any("past its nominal travel" in w for w in warned), warned
    assert any("not above the joint's zero" in w or "not below the joint's zero" in w for w in warned), warned
    assert ("\n== RF.1 hip yaw (coxa), channel 0 ==", "bold") in script.said
    # the changes were shown against the file, then written in one save with a backup and history
    (rows,) = script.shown
    assert ("legs.RF.joints[0].channel", "0", "4") in rows
    assert (robot.parent / "robot.yaml.bak").read_bytes() == original
    assert len(after.history) == len(rows)
    assert all(e.note.startswith("spidercal calibrate") for e in after.history)
    assert not progress_path(robot).exists()
    assert script.said[-1][0].startswith(f"saved {len(rows)} change(s) to ")


def test_a_stopped_pass_keeps_its_progress_and_resumes(robot, tmp_path):
    state = tmp_path / "st.json"
    order = [("RF", 1), ("RF", 2), ("RF", 3)]
    # RF.1 done (zero at +0.02), then the answers run out in RF.2's zero
    result, script, _ = run_pass(robot, ["y", "y", "+0.02", "", "k", "k", "y", "y"], order, state)
    assert result.outcome == "ended"  # the answers ran out: not a quit, not an interrupt
    assert result.where.startswith("the answers ended at RF.2's zero, before the pass did; progress kept in ")
    assert "(1 of 3 servos done, 3 changes pending, nothing written to the profile yet)" in result.where
    assert read_profile(robot).history == []  # nothing written yet
    progress = json.loads(progress_path(robot).read_text())
    assert progress["done"] == ["RF.1"]
    assert [c["what"] for c in progress["changes"]][0] == "legs.RF.joints[0].assembly_offset"
    # again: RF.1 is skipped, RF.2 and RF.3 kept as they are; then declined, then saved
    result, script, calibration = run_pass(robot, ["y", "y", "k", "k", "k"] * 2 + ["n"], order, state)
    assert script.said[0][0] == "resuming: 1 servo(s) done (RF.1), 3 change(s) pending"  # the zero and the limits it moved
    assert all("RF.1" not in q for q in script.questions[:-1])
    assert result.outcome == "declined" and read_profile(robot).history == []
    assert progress_path(robot).exists()
    result, script, _ = run_pass(robot, ["y"], order, state)
    assert result.outcome == "saved"
    assert float(read_profile(robot).joint("RF", 1).assembly_offset) == pytest.approx(-0.02, abs=1e-12)


def test_a_pass_refuses_a_profile_changed_since_its_progress(robot, tmp_path):
    result, _, _ = run_pass(robot, ["y", "y", "+0.02", "", "k", "k"], [("RF", 1), ("RF", 2)], tmp_path / "st.json")
    assert result.outcome == "ended"
    robot.write_text(robot.read_text().replace("name: robot", "name: robot2"))
    with pytest.raises(Refused, match="changed since the calibration"):
        CalibrationPass(read_profile(robot), Script([]).callbacks())
    # --restart drops the old progress
    calibration = CalibrationPass(read_profile(robot), Script([]).callbacks(), restart=True)
    assert calibration.session.done == [] and calibration.session.changes == []


def test_nothing_to_write_when_every_value_was_kept(robot, tmp_path):
    original = robot.read_bytes()
    result, script, _ = run_pass(robot, ["y", "y", "k", "k", "k"], [("LB", 3)], tmp_path / "st.json")
    assert result.outcome == "unchanged"
    assert script.said[-1] == ("no changes: the profile already holds these values", None)
    assert robot.read_bytes() == original and not progress_path(robot).exists()


def test_q_quits_and_ctrl_c_interrupts_each_saying_where_with_the_progress_kept(robot, tmp_path):
    from spidercal.errors import Interrupted

    order = [("RF", 1), ("RF", 2)]
    result, script, _ = run_pass(robot, ["y", "y", "q"], order, tmp_path / "st.json")
    assert result.outcome == "quit" and result.where == "RF.1's zero"
    assert script.said[-1][0].startswith("\nquit at RF.1's zero; progress kept in ")
    assert progress_path(robot).exists() and read_profile(robot).history == []

    class CtrlC(Script):
        def ask(self, question):
            if "negative limit" in question:
                raise KeyboardInterrupt
            return super().ask(question)

    script = CtrlC(["y", "y", "k"])
    calibration = CalibrationPass(read_profile(robot), script.callbacks(), restart=True)
    rig = Rig(calibration.profile, backend_for("dry-run", calibration.profile, state=str(tmp_path / "st2.json")), realtime=False)
    with pytest.raises(Interrupted) as caught:
        calibration.run(rig, order)
    message = str(caught.value)
    assert message.startswith("calibrate stopped at RF.1's negative limit; the servo holds where it is, powered; "
                              "progress kept in ")
    assert "run the same command again to resume" in message
    assert progress_path(robot).exists()


def test_the_changes_read_as_written_not_as_python():
    from spidercal.calibration import _mirrored, _written
    from spidercal.profile.model import Expr
    from spidercal.units import evaluate

    def expr(text):
        return Expr(evaluate(text).value, text)

    assert _written(None) == "(not set: the servo's edge)"
    assert _written(0.7553981633974483) == "0.7554"
    assert _written(-1e-12) == "0" and _written(2.0) == "2"
    # a flipped direction mirrors one signed term by its sign, a longer expression in brackets
    assert _mirrored(expr("-0.25pi"), 0.0).text == "0.25pi"
    assert _mirrored(expr("0.25pi"), 0.0).text == "-0.25pi"
    assert _mirrored(expr("0.34pi+0.02"), 0.0).text == "-(0.34pi+0.02)"
    for text in ("-0.25pi", "0.34pi+0.02", "12deg"):
        assert float(_mirrored(expr(text), 0.0)) == pytest.approx(-evaluate(text).value, abs=1e-12)
