"""The backend options of every command that drives servos, declared once: :class:`RigOptions`.

A command takes one ``rig_options: RigOptions = RigOptions()`` parameter and is decorated
with :func:`with_rig_options`, which puts ``--backend``, ``--port``, ``--baud``,
``--device-number`` and ``--state`` in its place (typer reads the command's
``__signature__``) and hands the command their values as one :class:`RigOptions`::

    @app.command("stand")
    @with_rig_options
    def stand(speed: float = ..., profile: Optional[str] = profile_option(),
              rig_options: RigOptions = RigOptions()) -> None:
        rig = open_rig(load_for_motion(profile), rig_options)
"""

from __future__ import annotations

import functools
import inspect
from dataclasses import dataclass, field
from pathlib import Path
from typing import Optional

import typer

BACKEND_HELP = "dry-run (simulated servos, the default), maestro, ssc32 or sim (the robot in a physics simulator; needs MuJoCo)."


@dataclass(frozen=True)
class RigOptions:
    """What a command was told about the controller. None: not given."""

    backend: str = "dry-run"
    port: Optional[str] = None
    baud: Optional[int] = None
    device_number: Optional[int] = None
    state: Optional[str] = None
    #: the options whose value came from the environment (SPIDERCAL_BACKEND, SPIDERCAL_PORT),
    #: not the command line: defaults for the backends that take them, never refused
    from_environment: frozenset = field(default=frozenset())


def _parameters() -> list[inspect.Parameter]:
    """The typer parameters of :class:`RigOptions`, fresh for each command."""
    keyword = inspect.Parameter.KEYWORD_ONLY
    return [
        inspect.Parameter("backend", keyword, annotation=str, default=typer.Option(
            "dry-run", "--backend", "-b", help=BACKEND_HELP + " Or set SPIDERCAL_BACKEND.", metavar="BACKEND",
            envvar="SPIDERCAL_BACKEND", show_envvar=False)),
        inspect.Parameter("port", keyword, annotation=Optional[str], default=typer.Option(
            None, "--port", help="Serial port or URL: /dev/ttyACM0, COM3, socket://host:port, a pty. "
            "Or set SPIDERCAL_PORT.", envvar="SPIDERCAL_PORT", show_envvar=False)),
        inspect.Parameter("baud", keyword, annotation=Optional[int], default=typer.Option(
            None, "--baud", help="Baud rate. Default: the profile's controller.baud.")),
        inspect.Parameter("device_number", keyword, annotation=Optional[int], default=typer.Option(
            None, "--device-number", help="Maestro: use the Pololu protocol with this device number.")),
        inspect.Parameter("state", keyword, annotation=Optional[str], default=typer.Option(
            None, "--state", help="dry-run: the state file (default ~/.local/state/spidercal/dry-run.json).")),
    ]


_CONTEXT = "rig_options_context_"  # the click context, to tell the command line from the environment


def with_rig_options(command):
    """Decorate a command whose parameter defaulting to a :class:`RigOptions` is to be the
    backend options: the options appear in its place in ``--help``, in that order."""
    signature = inspect.signature(command)
    targets = [name for name, p in signature.parameters.items() if isinstance(p.default, RigOptions)]
    if len(targets) != 1:
        raise TypeError(f"{command.__name__}: give it one parameter defaulting to RigOptions()")
    target = targets[0]
    added = _parameters()
    names = [p.name for p in added]
    clash = set(names + [_CONTEXT]) & set(signature.parameters)
    if clash:
        raise TypeError(f"{command.__name__}: its parameters {', '.join(sorted(clash))} clash with the backend options")
    params = []
    for p in signature.parameters.values():
        if p.name == target:
            params += added
        else:
            params.append(p.replace(kind=inspect.Parameter.KEYWORD_ONLY) if p.kind is inspect.Parameter.POSITIONAL_OR_KEYWORD else p)
    params.append(inspect.Parameter(_CONTEXT, inspect.Parameter.KEYWORD_ONLY, annotation=typer.Context))

    @functools.wraps(command)
    def run(*args, **kwargs):
        ctx = kwargs.pop(_CONTEXT, None)
        values = {name: kwargs.pop(name) for name in names}
        from_env = frozenset(name for name in names if ctx is not None and _from_environment(ctx, name))
        kwargs[target] = RigOptions(**values, from_environment=from_env)
        return command(*args, **kwargs)

    run.__signature__ = signature.replace(parameters=params)
    annotations = {k: v for k, v in getattr(command, "__annotations__", {}).items() if k != target}
    annotations.update({p.name: p.annotation for p in added}, **{_CONTEXT: typer.Context})
    run.__annotations__ = annotations
    return run


def _from_environment(ctx, name: str) -> bool:
    source = ctx.get_parameter_source(name)
    return getattr(source, "name", None) == "ENVIRONMENT"


def open_rig(profile, rig_options: RigOptions, realtime: bool = True):
    """A Rig on the backend asked for. Between commands it remembers the pulses each
    controller was last sent (``targets.json`` beside the dry-run state), so that a
    reading that disagrees with them is caught; the simulator starts afresh each time."""
    from ..backends import backend_for
    from ..backends.dryrun import default_state_path
    from ..rig import Rig

    o = rig_options
    device = backend_for(o.backend, profile, o.port, o.baud, o.device_number, o.state, from_environment=o.from_environment)
    memory = None
    if not device.starts_afresh:
        memory = (Path(o.state).parent if o.state else default_state_path().parent) / "targets.json"
    return Rig(profile, device, realtime=realtime, memory=memory, memory_key=f"{o.backend}:{device.where}")


def refuse_fast_on_metal(backend: str) -> None:
    """``--fast`` only where no servos of metal are driven (:attr:`Backend.simulated`); else
    :class:`~spidercal.errors.BadInput` (exit 2)."""
    from ..backends import backend_class
    from ..errors import BadInput

    if not backend_class(backend).simulated:
        raise BadInput("--fast: only the dry-run and sim backends may skip real-time pacing")
