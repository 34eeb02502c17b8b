"""A save edits a CRLF file in CRLF (issue 18, item 10): the lines it adds end as the file's do."""

from __future__ import annotations

import re

from spidercal.profile import read_profile, save_profile


def _saved(tmp_path, reference_text, newline: str) -> bytes:
    path = tmp_path / "robot.yaml"
    path.write_bytes(reference_text.replace("\n", newline).encode("utf-8"))
    profile = read_profile(path)
    profile.record("legs.RF.joints[1].assembly_offset", 0.05, note="re-seated")
    profile.record("legs.RF.joints[1].negative_limit", -1.0, note="found the edge\nby hand")  # a new line in the joint
    save_profile(profile, path)
    raw = path.read_bytes()
    assert read_profile(path) == profile
    assert b"# " in raw and b"assembly_offset: 0.05" in raw  # edited in place: the comments stay
    return raw


def test_a_record_on_a_crlf_file_keeps_it_crlf(tmp_path, reference_text):
    raw = _saved(tmp_path, reference_text, "\r\n")
    bare = [m.start() for m in re.finditer(rb"(?<!\r)\n", raw)]
    assert not bare, [raw[max(0, i - 40):i + 1] for i in bare[:3]]
    assert b"negative_limit: -1.0\r\n" in raw and b"note: re-seated\r\n" in raw


def test_a_record_on_an_lf_file_stays_lf(tmp_path, reference_text):
    raw = _saved(tmp_path, reference_text, "\n")
    assert b"\r" not in raw
