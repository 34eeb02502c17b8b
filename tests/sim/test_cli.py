"""The command line with the simulator: `sim export`, and bring-up with `--backend sim`."""

from __future__ import annotations

import mujoco
import pytest



@pytest.mark.parametrize("command", [
    ["stand"],
    ["home"],
    ["stand", "--speed", "3"],
    ["jog", "RF.1", "--to", "0.2"],
    ["jog", "LB.2", "--us", "1500"],
    ["relax"],
    ["relax", "RB.3"],
])
def test_bring_up_commands_run_on_the_simulated_robot(cli, command):
    r = cli(*command, "--backend", "sim")
    assert r.returncode == 0, r.stderr
    assert "sim: MuJoCo" in r.stdout and "Traceback" not in r.stderr


def test_the_safety_gate_stands_between_a_command_and_the_simulator(cli):
    r = cli("jog", "RF.2", "--to", "3", "--backend", "sim")
    assert r.returncode == 1
    assert "RF.2" in r.stderr and "positive_limit" in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_backend_help_names_sim(cli):
    r = cli("stand", "--help")
    assert "sim" in r.stdout.split("--backend", 1)[1]


def test_export_writes_a_model_mujoco_loads(cli, tmp_path):
    out = tmp_path / "robot.xml"
    r = cli("sim", "export", "-o", str(out), "--foot-radius", "5mm", "--friction", "0.8")
    assert r.returncode == 0, r.stderr
    assert str(out) in r.stdout
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.nu == 12 and model.geom("LB_foot").size[0] == pytest.approx(0.005)
    assert model.geom("floor").friction[0] == pytest.approx(0.8)
    assert [model.joint(j).name for j in range(1, model.njnt)] == [f"{leg}_{j}" for leg in ("RF", "RB", "LF", "LB") for j in (1, 2, 3)]


def test_export_to_standard_output_of_a_named_profile(cli, reference_path):
    r = cli("sim", "export", str(reference_path))
    assert r.returncode == 0, r.stderr
    assert r.stdout.startswith("<mujoco") and r.stdout.rstrip().endswith("</mujoco>")
    mujoco.MjModel.from_xml_string(r.stdout)


@pytest.mark.parametrize("args, message", [
    (["-o", "{tmp}/no/such/folder/robot.xml"], "does not exist"),
    (["-o", "{tmp}"], "is a folder"),
    (["--foot-radius", "0"], "--foot-radius"),
    (["--friction", "-1"], "--friction"),
    (["no-such-profile"], "no-such-profile"),
])
def test_export_errors_are_one_line_and_exit_2(cli, tmp_path, args, message):
    r = cli("sim", "export", *(a.replace("{tmp}", str(tmp_path)) for a in args))
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("spidercal: error:") and message in lines[0]
    assert not list(tmp_path.rglob("*.xml"))


def test_export_of_an_unreadable_profile_names_the_problem(cli, tmp_path, reference_text):
    bad = tmp_path / "bad.yaml"
    bad.write_text(reference_text.replace("d2: 7.5", "d2: seven", 1), encoding="utf-8")
    r = cli("sim", "export", str(bad), "-o", str(tmp_path / "robot.xml"))
    assert r.returncode == 2 and "bad.yaml:" in r.stderr and "Traceback" not in r.stderr
