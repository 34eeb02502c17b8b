"""The profiles shipped with spidercal, and finding a profile by path or by name."""

from __future__ import annotations

from pathlib import Path

from ..errors import BadInput

DEFAULT_PROFILE = "komaromi-2022"


def bundled_dir() -> Path:
    """The folder of the profiles shipped with spidercal.

    In an installed wheel they live in ``spidercal/_profiles``; in a source
    checkout, in the top-level ``profiles/`` folder.
    """
    package = Path(__file__).resolve().parent.parent
    installed = package / "_profiles"
    if installed.is_dir():
        return installed
    return package.parent / "profiles"


def bundled_profiles() -> dict[str, Path]:
    """Bundled profile names → files."""
    folder = bundled_dir()
    return {p.stem: p for p in sorted(folder.glob("*.yaml"))} if folder.is_dir() else {}


def resolve_profile(name_or_path: str | Path | None) -> Path:
    """A profile file from a path or the name of a bundled profile (default: the reference robot)."""
    if name_or_path is None:
        name_or_path = DEFAULT_PROFILE
    path = Path(name_or_path)
    if path.exists() or path.suffix in (".yaml", ".yml") or len(path.parts) > 1:
        return path
    # `profile new myspider` writes myspider.yaml: the same name finds it again
    for suffix in (".yaml", ".yml"):
        if path.with_name(path.name + suffix).is_file():
            return path.with_name(path.name + suffix)
    bundled = bundled_profiles()
    if str(name_or_path) in bundled:
        return bundled[str(name_or_path)]
    names = ", ".join(bundled) or "none"
    raise BadInput(f"--profile: no file {str(name_or_path)!r} (nor {str(name_or_path)!r}.yaml) and no bundled "
                   f"profile of that name (bundled: {names})")
