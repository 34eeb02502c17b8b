"""Profiles: the YAML file that holds one robot's geometry and calibration.

``read_profile(path)`` parses (raising :class:`~spidercal.errors.ProfileError`
with every problem of the file), ``save_profile(profile)`` writes atomically
with a backup, ``resolve_profile(name_or_path)`` finds a file or a bundled
profile by name (``komaromi-2022`` is the default).
"""

from __future__ import annotations

from pathlib import Path

from .bundled import DEFAULT_PROFILE, bundled_dir, bundled_profiles, resolve_profile
from .load import FORMAT_VERSION, parse_profile, read_profile
from .model import Expr, HistoryEntry, Joint, Leg, Profile, ServoSpec, parse_leg, parse_servo, servo_name

# saving is imported when first used: `spidercal validate` reads, and never writes
_SAVING = ("backup_path", "dump_profile", "save_profile")


def __getattr__(name: str):
    if name in _SAVING:
        from . import save

        return getattr(save, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

__all__ = [
    "DEFAULT_PROFILE",
    "FORMAT_VERSION",
    "Expr",
    "HistoryEntry",
    "Joint",
    "Leg",
    "Profile",
    "ServoSpec",
    "backup_path",
    "bundled_dir",
    "bundled_profiles",
    "dump_profile",
    "load",
    "parse_leg",
    "parse_profile",
    "parse_servo",
    "read_profile",
    "resolve_profile",
    "save_profile",
    "servo_name",
]


def load(name_or_path: str | Path | None = None) -> Profile:
    """Resolve and read a profile (see :func:`resolve_profile`)."""
    return read_profile(resolve_profile(name_or_path))
