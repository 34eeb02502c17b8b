"""The command line: thin typer commands over the library, errors in one place.

Every command parses its input, calls one library function and renders the
result. Errors become one line on stderr and an exit code (docs/reference.md#exit-codes) here, in
:func:`main`, and nowhere else; ``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import os
import sys

import typer

from .. import __version__
from ..errors import ExitStatus, Interrupted, ProfileError, SpidercalError
from .helptext import ORDER, SHORT, Group, short_help
from .helptext import install as install_help

HELP = """\
Bring up, calibrate and walk a four-legged, twelve-servo spider robot.

Profiles are YAML files holding a robot's geometry and calibration; the bundled
reference robot (komaromi-2022) is used whenever --profile is not given.
Units: cm and rad; values may carry units (20mm, 45deg, 0.25pi).

Exit codes: 0 ok, 1 refused or invalid (nothing moved), 2 bad input,
3 device or communication error, 130 interrupted (143 SIGTERM, 129 SIGHUP).
Reference (fields, traces, exit codes): docs/reference.md in the repository.
"""

#: the module that holds each command; it is imported when the command runs or shows its
#: help, not at every start (spidercal --help lists them from helptext.SHORT)
COMMANDS = {
    "validate": "validate_cmd", "profile": "profile_cmd", "reach": "kinematics_cmd", "fk": "kinematics_cmd",
    "ik": "kinematics_cmd", "ports": "bringup_cmd", "emulate": "emulate_cmd", "status": "status_cmd",
    "jog": "bringup_cmd", "record": "bringup_cmd", "calibrate": "calibrate_cmd", "stand": "bringup_cmd",
    "home": "bringup_cmd", "relax": "bringup_cmd", "walk": "walk_cmd", "drive": "drive_cmd", "trace": "trace_cmd", "export": "export_cmd",
    "sim": "sim_cmd",
}


class Root(Group):
    """The top-level command: its commands are built the first time they are asked for."""

    def list_commands(self, ctx):
        names = set(COMMANDS) | set(self.commands)
        return [n for n in ORDER if n in names] + sorted(names - set(ORDER))

    def get_command(self, ctx, name):
        if name not in self.commands and name in COMMANDS:
            built = load_command(name)
            if built is not None:
                self.commands[name] = built
        return self.commands.get(name)

    def format_commands(self, ctx, formatter) -> None:
        rows = [(name, SHORT[name] if name in SHORT else short_help(self.get_command(ctx, name)))
                for name in self.list_commands(ctx)]
        with formatter.section("Commands"):
            formatter.write_dl(rows)


app = typer.Typer(
    name="spidercal",
    help=HELP,
    cls=Root,
    no_args_is_help=True,
    add_completion=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,
    context_settings={"help_option_names": ["-h", "--help"]},
)


def load_command(name: str):
    """Import the module of command ``name`` (it registers on :data:`app`) and build its
    click command, with spidercal's help layout."""
    import importlib

    import typer.main

    importlib.import_module(f"{__name__}.{COMMANDS[name]}")
    install_help(app)
    for info in app.registered_commands:
        if (info.name or info.callback.__name__) == name:
            return typer.main.get_command_from_info(info, pretty_exceptions_short=app.pretty_exceptions_short,
                                                    rich_markup_mode=app.rich_markup_mode)
    for info in app.registered_groups:
        if info.name == name:
            return typer.main.get_group_from_info(info, pretty_exceptions_short=app.pretty_exceptions_short,
                                                  suggest_commands=getattr(app, "suggest_commands", True),
                                                  rich_markup_mode=app.rich_markup_mode)
    return None


def _version(value: bool) -> None:
    if value:
        typer.echo(f"spidercal {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
    debug: bool = typer.Option(False, "--debug", help="Show Python tracebacks on errors (for bug reports)."),
) -> None:
    """Bring up, calibrate and walk a four-legged, twelve-servo spider robot."""


install_help(app)


def _error_line(message: str) -> None:
    from ..untrusted import escaped_lines

    # a message may quote a file or a device: every control character in it shows as an escape
    first, *rest = escaped_lines(message.rstrip("\n")) if message else [""]
    sys.stderr.write(f"spidercal: error: {first}\n")
    for line in rest:
        sys.stderr.write(f"  {line}\n")


class Stopped(KeyboardInterrupt):
    """SIGTERM or SIGHUP: handled exactly like Ctrl-C (streaming stops at once, the servos
    hold), then exit 128 + the signal's number (143, 129)."""

    def __init__(self, signum: int):
        super().__init__(signum)
        self.signum = signum


_signalled: list[int] = []  # the signal that stopped this run (typer swallows the exception)


def _on_signal(signum, frame) -> None:
    _signalled.append(signum)
    raise Stopped(signum)


def _interrupted(exc: BaseException | None = None) -> int:
    """The line and the exit code of an interrupt: Ctrl-C 130, SIGTERM 143, SIGHUP 129.

    An :class:`~spidercal.errors.Interrupted` says where the command stopped; a bare one only
    that it did."""
    import signal

    from ..errors import Interrupted

    from ..untrusted import escaped

    told = escaped(str(exc)) if isinstance(exc, Interrupted) else ""
    held = " (any servos that were moving hold where they are, powered; `spidercal relax` turns them off)"
    if not _signalled:
        sys.stderr.write(f"spidercal: {told or 'interrupted' + held}\n")
        return ExitStatus.INTERRUPTED
    signum = _signalled[-1]
    name = signal.Signals(signum).name
    sys.stderr.write(f"spidercal: stopped by {name}" + (f": {told}\n" if told else f"{held}\n"))
    return 128 + signum


def _install_signals() -> None:
    import signal

    for name in ("SIGTERM", "SIGHUP"):
        number = getattr(signal, name, None)
        if number is not None:
            try:
                signal.signal(number, _on_signal)
            except (ValueError, OSError):  # not the main thread (a test runner's worker)
                pass


def _usage_message(exc) -> str:
    """click's usage error as one line in our words: what is wrong, and where the help is.

    ``Invalid value for 'what': Value error, 'limit' is not one of …`` becomes
    ``record WHAT: 'limit' is not one of zero, negative-limit, …``; ``Missing argument 'what'.
    Choose from:\n\tzero,…`` becomes ``record: WHAT is missing (zero, negative-limit, …)``.
    """
    import re

    from .helptext import param_choices, argument_word

    ctx = getattr(exc, "ctx", None)
    command = ctx.command_path if ctx is not None else "spidercal"
    where = command.removeprefix("spidercal").strip()
    param = getattr(exc, "param", None)
    name = None
    if param is not None:
        name = argument_word(param).strip("[].") if param.param_type_name == "argument" else max(param.opts, key=len)
    kind = type(exc).__name__
    text = exc.format_message()
    text = text.replace("Value error, ", "")
    # typer 0.29 (pydantic) and earlier (click) word a value that is not a number differently
    text = re.sub(r"Input should be a valid (number|integer)[^.]*", lambda m: f"not {'a number' if m[1] == 'number' else 'a whole number'}", text)
    text = re.sub(r"('[^']*') is not a valid (float|integer)", lambda m: f"{m[1]} is not {'a number' if m[2] == 'float' else 'a whole number'}", text)
    text = re.sub(r"'([^']*)' is not one of ((?:'[^']*'(?:, )?)+)",
                  lambda m: f"'{m[1]}' is not one of " + ", ".join(re.findall(r"'([^']*)'", m[2])), text)
    if kind == "MissingParameter" and name:
        choices = param_choices(param)
        text = f"{name} is missing" + (f" ({', '.join(str(c) for c in choices)})" if choices else "")
    elif kind == "BadParameter" and name:
        text = re.sub(r"^Invalid value for [^:]*: ", "", text)
        text = f"{name}: {text}"
    text = re.sub(r"^Option '([^']*)' requires an argument", r"\1 needs a value", text)
    text = re.sub(r"^Got unexpected extra argument(?:\(s\)|s)? \((.*)\)$", r"unexpected extra argument: \1", text)
    text = " ".join(text.split()).rstrip(".")
    text = re.sub(r"^(No such|Missing|Invalid)", lambda m: m[1].lower(), text)
    prefix = f"{where}: " if where else ""
    return f"{prefix}{text} (see {command} --help)"


def _show_warnings() -> None:
    """Library warnings (a state file that could not be written) as one line each."""
    import warnings

    def show(message, category, filename, lineno, file=None, line=None):
        from ..untrusted import escaped

        sys.stderr.write(f"spidercal: warning: {escaped(str(message))}\n")

    warnings.showwarning = show


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; return the exit code (never raises, except with --debug)."""
    _install_signals()
    _show_warnings()
    # typer ≥ 0.29 carries its own click; older ones use click itself
    usage_error = getattr(typer, "TyperException", None)
    if usage_error is None:  # pragma: no cover - older typer
        import click

        usage_error = click.ClickException
    install_help(app)  # commands a module registered since (an import from elsewhere) get the help layout too
    args = list(sys.argv[1:] if argv is None else argv)
    debug = "--debug" in args or os.environ.get("SPIDERCAL_DEBUG") not in (None, "", "0")
    try:
        result = app(args=args, prog_name="spidercal", standalone_mode=False)
        if result == ExitStatus.INTERRUPTED:  # a Ctrl-C (or a signal) that typer caught and returned
            return _interrupted()
        return int(result or 0) if isinstance(result, int) else 0
    except typer.Exit as exc:
        if exc.exit_code == ExitStatus.INTERRUPTED:  # typer turns Ctrl-C into Exit(130)
            return _interrupted(exc)
        return exc.exit_code
    except typer.Abort as exc:
        return _interrupted(exc)
    except usage_error as exc:
        if debug:
            raise
        _error_line(_usage_message(exc))
        return ExitStatus.BAD_INPUT if exc.exit_code == 2 else exc.exit_code
    except KeyboardInterrupt as exc:
        if debug:
            raise
        return _interrupted(exc)
    except Interrupted as exc:
        if debug:
            raise
        return _interrupted(exc)
    except ProfileError as exc:
        if debug:
            raise
        from ..untrusted import escaped

        for problem in exc.problems:
            sys.stderr.write(f"{escaped(str(problem))}\n")
        from ..units import count

        sys.stderr.write(f"spidercal: error: {count(len(exc.problems), 'problem')} reading the profile\n")
        return exc.exit_code
    except SpidercalError as exc:
        if debug:
            raise
        _error_line(str(exc))
        return exc.exit_code
    except BrokenPipeError:
        # e.g. `spidercal validate --format json | head`
        try:
            sys.stdout = open(os.devnull, "w")
        except OSError:
            pass
        return ExitStatus.OK
    except Exception as exc:  # noqa: BLE001 - the one place that turns bugs into one line
        if debug:
            raise
        _error_line(f"internal error: {type(exc).__name__}: {exc} (run with --debug for the traceback)")
        return ExitStatus.REFUSED
