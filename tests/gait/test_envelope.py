"""The crawl's gaits per direction: worked out once, kept between runs under the profile's
motion digest, and never trusted from a file that cannot be read."""

from __future__ import annotations

import copy

import pytest

from spidercal.gait import envelope
from spidercal.gait.envelope import Envelope, cache_dir, motion_digest
from spidercal.profile import load

PROFILE = load()
FORWARD = (0.0, 10.0, 0.0)


def test_the_cache_goes_where_the_environment_says(monkeypatch, tmp_path):
    monkeypatch.setenv("SPIDERCAL_CACHE", "off")
    assert cache_dir() is None
    monkeypatch.setenv("SPIDERCAL_CACHE", str(tmp_path / "mine"))
    assert cache_dir() == tmp_path / "mine"
    monkeypatch.delenv("SPIDERCAL_CACHE")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert cache_dir() == tmp_path / "xdg" / "spidercal"


def test_a_gait_is_worked_out_once_and_read_back(monkeypatch, tmp_path):
    monkeypatch.setenv("SPIDERCAL_CACHE", str(tmp_path))
    first = Envelope(PROFILE).gait(FORWARD)
    assert (tmp_path / f"gaits-{motion_digest(PROFILE)}.json").exists()

    def no_design(*args):
        raise AssertionError("worked out again, where the cache had it")

    monkeypatch.setattr(envelope, "design", no_design)
    assert Envelope(PROFILE).gait(FORWARD) == first


def test_what_moves_the_robot_keys_the_cache_and_a_bad_file_is_no_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("SPIDERCAL_CACHE", str(tmp_path))
    Envelope(PROFILE).gait(FORWARD)
    higher = copy.deepcopy(PROFILE)
    higher.gait.step_height = float(PROFILE.gait.step_height) + 0.5
    assert motion_digest(higher) != motion_digest(PROFILE)
    renamed = copy.deepcopy(PROFILE)
    renamed.name = "another name"
    assert motion_digest(renamed) == motion_digest(PROFILE)
    (tmp_path / f"gaits-{motion_digest(PROFILE)}.json").write_text('{"gaits": {"0,0": {"heading": 0}}}')
    calls = []
    real = envelope.design
    monkeypatch.setattr(envelope, "design", lambda *a: calls.append(a) or real(*a))
    assert Envelope(PROFILE).gait(FORWARD).top_speed > 5.0
    assert len(calls) == 1  # worked out again, not read from the broken file


def test_nothing_is_kept_with_the_cache_off(monkeypatch, tmp_path):
    monkeypatch.setenv("SPIDERCAL_CACHE", "off")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    monkeypatch.setattr("pathlib.Path.home", lambda: pytest.fail("looked for a home cache"))
    Envelope(PROFILE).gait(FORWARD)
    assert list(tmp_path.iterdir()) == []
