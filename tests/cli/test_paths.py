"""Where a command writes, and which profile, port and backend it takes by default (issue 11).

In-process: ``spidercal.cli.main`` with the environment and capsys.
"""

from __future__ import annotations

import json

import pytest

from spidercal.cli import main


def one_line(capsys) -> str:
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert "Traceback" not in err[0] and "internal error" not in err[0]
    return err[0]


@pytest.mark.parametrize("option, where, expected", [
    ("--plot", "missing/dir/w.png", "--plot: {tmp}/missing/dir does not exist (make it first, or write somewhere else)"),
    ("--trace", "missing/w.jsonl", "--trace: {tmp}/missing does not exist (make it first, or write somewhere else)"),
    ("--trace", "a-file/w.jsonl", "--trace: {tmp}/a-file is not a folder"),
    ("--trace", ".", "--trace: {tmp} is a folder; give a file name in it"),
])
def test_an_output_that_cannot_be_written_is_exit_2_before_anything_is_planned(tmp_path, capsys, option, where, expected):
    (tmp_path / "a-file").write_text("", encoding="utf-8")
    target = tmp_path / where if where != "." else tmp_path
    code = main(["walk", "--dz", "5", "--fast", option, str(target), "--state", str(tmp_path / "s.json")])
    assert code == 2
    assert one_line(capsys) == "spidercal: error: " + expected.format(tmp=tmp_path)
    assert not (tmp_path / "s.json").exists()  # nothing moved, not even connected


def test_profile_new_into_a_missing_folder_is_exit_2(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert main(["profile", "new", "sub/dir/x"]) == 2
    assert one_line(capsys) == "spidercal: error: NAME: sub/dir does not exist (make it first, or write somewhere else)"


def test_the_profile_port_and_backend_come_from_the_environment(tmp_path, capsys, monkeypatch, reference_text):
    mine = tmp_path / "mine.yaml"
    mine.write_text(reference_text.replace("name: komaromi-2022", "name: mine"), encoding="utf-8")
    monkeypatch.setenv("SPIDERCAL_PROFILE", str(mine))
    assert main(["walk", "--dz", "5", "--plan", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["profile"] == "mine"
    monkeypatch.setenv("SPIDERCAL_BACKEND", "maestro")
    monkeypatch.setenv("SPIDERCAL_PORT", str(tmp_path / "no-such-port"))
    assert main(["jog", "RF.2", "--to", "0.1"]) == 3  # the environment's backend and port were tried
    assert f"{tmp_path / 'no-such-port'}: no such port" in one_line(capsys)
    # an option on the command line still wins
    assert main(["jog", "RF.2", "--to", "0.1", "--backend", "dry-run", "--state", str(tmp_path / "s.json")]) == 0
