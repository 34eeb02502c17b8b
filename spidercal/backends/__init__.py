"""Servo controller backends, behind one interface (:class:`.base.Backend`) and a registry.

After python-can's model: a dict of ``name -> (module, class)`` imported only
when used, plus the ``spidercal.backends`` entry-point group for third-party
controllers. ``dry-run`` is a real, registered backend with the same checks as
hardware; the tests use it, and the emulators, over the same code paths.
``sim`` (:mod:`spidercal.sim`) drives a physics simulation of the robot the
profile describes (needs MuJoCo: the ``sim`` extra).
"""

from __future__ import annotations

import importlib
from typing import Any

from ..errors import BadInput
from .base import Backend

BACKENDS: dict[str, tuple[str, str]] = {
    "dry-run": ("spidercal.backends.dryrun", "DryRunBackend"),
    "maestro": ("spidercal.backends.maestro", "MaestroBackend"),
    "ssc32": ("spidercal.backends.ssc32", "Ssc32Backend"),
    "sim": ("spidercal.sim.backend", "SimBackend"),
}

ENTRY_POINT_GROUP = "spidercal.backends"


def backend_names() -> list[str]:
    names = list(BACKENDS)
    try:
        from importlib.metadata import entry_points

        names += [ep.name for ep in entry_points(group=ENTRY_POINT_GROUP) if ep.name not in BACKENDS]
    except Exception:  # noqa: BLE001 - broken third-party metadata must not break the built-ins
        pass
    return names


def backend_class(name: str) -> type[Backend]:
    if name in BACKENDS:
        module, cls = BACKENDS[name]
        return getattr(importlib.import_module(module), cls)
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        if ep.name == name:
            return ep.load()
    raise BadInput(f"--backend: unknown backend {name!r} (known: {', '.join(backend_names())})")


def open_backend(name: str, **options: Any) -> Backend:
    """A backend by name, not yet connected; ``options`` go to its constructor."""
    cls = backend_class(name)
    try:
        return cls(**options)
    except (TypeError, ValueError) as exc:
        raise BadInput(f"--backend {name}: {exc}") from None


def backend_for(name: str, profile, port: str | None = None, baud: int | None = None,
                device_number: int | None = None, state: str | None = None) -> Backend:
    """The backend a command asked for, set up from the profile's controller section."""
    c = profile.controller
    if name == "dry-run":
        return open_backend(name, channels=c.channel_count, state=state)
    if name == "maestro":
        if not port:
            raise BadInput("--port is needed with --backend maestro (spidercal ports lists the ports)")
        return open_backend(name, port=port, channels=c.channel_count, baud=baud or c.baudrate, device_number=device_number)
    if name == "sim":
        return open_backend(name, channels=c.channel_count, profile=profile)
    if name == "ssc32":
        if not port:
            raise BadInput("--port is needed with --backend ssc32 (spidercal ports lists the ports)")
        return open_backend(name, port=port, channels=32, baud=baud or (c.baudrate if c.type == "ssc32" else 9600))
    return open_backend(name, port=port, channels=c.channel_count)
