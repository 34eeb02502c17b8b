"""Fixtures the engine's tests share: the bundled profile and its robot, once per module."""

from __future__ import annotations

import pytest

from spidercal.profile import bundled_dir, parse_profile
from spidercal.robot import Robot


@pytest.fixture(scope="module")
def profile():
    path = bundled_dir() / "komaromi-2022.yaml"
    return parse_profile(path.read_text(encoding="utf-8"), path.name)


@pytest.fixture(scope="module")
def robot(profile):
    return Robot(profile)
