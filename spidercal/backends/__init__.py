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
from typing import Iterable

from ..errors import BadInput, DeviceError
from .base import Backend, default_from_options, options_taken

BACKENDS: dict[str, tuple[str, str]] = {
    "dry-run": ("spidercal.backends.dryrun", "DryRunBackend"),
    "maestro": ("spidercal.backends.maestro", "MaestroBackend"),
    "ssc32": ("spidercal.backends.ssc32", "Ssc32Backend"),
    "sim": ("spidercal.sim.backend", "SimBackend"),
}

ENTRY_POINT_GROUP = "spidercal.backends"


def _plugins() -> list:
    """The entry points of the ``spidercal.backends`` group; none when the installed
    packages' metadata cannot be read (a broken third party must not break the built-ins)."""
    try:
        from importlib.metadata import entry_points

        return list(entry_points(group=ENTRY_POINT_GROUP))
    except Exception:  # noqa: BLE001 - whatever broken metadata raises
        return []


def backend_names() -> list[str]:
    """Every backend's name: the built-ins, then the plugins' (read from metadata, not imported)."""
    names = list(BACKENDS)
    names += [ep.name for ep in _plugins() if ep.name not in names]
    return names


def backend_class(name: str) -> type[Backend]:
    """The class registered as ``name``. Raises :class:`BadInput` (exit 2) for a name nobody
    registered, :class:`DeviceError` (exit 3) for a plugin that cannot be loaded — one line
    naming the plugin and what went wrong, as for a built-in whose software is missing."""
    if name in BACKENDS:
        module, cls = BACKENDS[name]
        return getattr(importlib.import_module(module), cls)
    for ep in _plugins():
        if ep.name == name:
            return _load_plugin(ep)
    raise BadInput(f"--backend: unknown backend {name!r} (known: {', '.join(backend_names())})")


def _load_plugin(ep) -> type[Backend]:
    dist = getattr(getattr(ep, "dist", None), "name", None)
    where = f"the plugin {ep.value}" + (f" (package {dist})" if dist else "")
    fix = f"reinstall or uninstall {dist}" if dist else f"fix or remove the {ENTRY_POINT_GROUP} entry point {ep.name}"
    try:
        cls = ep.load()
    except Exception as exc:  # noqa: BLE001 - a third party's import may raise anything
        lines = str(exc).strip().splitlines()
        text = lines[0] if lines else type(exc).__name__
        raise DeviceError(f"--backend {ep.name}: {where} cannot be loaded: {text}; {fix}") from None
    if not isinstance(cls, type):
        raise DeviceError(f"--backend {ep.name}: {where} is not a backend class; {fix}")
    return cls


def backend_for(name: str, profile, port: str | None = None, baud: int | None = None,
                device_number: int | None = None, state: str | None = None, *,
                from_environment: Iterable[str] = ()) -> Backend:
    """The backend a command asked for, not yet connected, built by its class's
    ``from_options`` from the options (None = not given) and the profile's controller section.

    An option the backend does not take is :class:`BadInput` (exit 2) — unless it is named in
    ``from_environment`` (its value came from SPIDERCAL_PORT, say, a default for the backends
    that take it): then it is left out.
    """
    cls = backend_class(name)
    options = {"port": port, "baud": baud, "device_number": device_number, "state": state}
    takes = options_taken(cls)
    for key in from_environment:
        if key in options and key not in takes:
            options[key] = None
    build = getattr(cls, "from_options", None)
    if build is None or getattr(build, "__func__", None) is Backend.from_options.__func__:
        # a third party's class without its own: the default, with the name it is registered as
        return default_from_options(cls, name, profile, **options)
    return build(profile, **options)
