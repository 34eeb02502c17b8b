"""Pieces every command uses: consoles, option parsing with units, the profile option."""

from __future__ import annotations

import math
import re
import sys

import typer

from ..errors import BadInput
from ..units import ANGLE, LENGTH, ExpressionError, no_negative_zero, parse_quantity  # noqa: F401 (for the commands)
from .helptext import Command

PROFILE_HELP = "Profile file, or the name of a bundled profile. Default: the reference robot komaromi-2022."


# A value that starts with a minus and a digit (-20, -0.3rad, -.5pi, -10deg) is a number,
# not an option: ``fk RF -0.5 0.2 0.3`` and ``jog RB.2 --by -10deg`` read as written, and a
# misspelled option (``--profil``) still gets click's "No such option … Did you mean".
_NEGATIVE_NUMBER = re.compile(r"^-\.?\d")


class NumbersCommand(Command):
    """A command whose positional values may be negative numbers."""

    def make_parser(self, ctx):
        parser = super().make_parser(ctx)
        base = type(parser)

        class Parser(base):  # the click parser of whichever click typer carries
            def _process_opts(self, arg, state):
                if _NEGATIVE_NUMBER.match(arg):
                    state.largs.append(arg)
                    return
                super()._process_opts(arg, state)

        parser.__class__ = Parser
        return parser


#: the keyword arguments of ``app.command`` for such a command
NUMBERS = {"cls": NumbersCommand, "context_settings": {"help_option_names": ["-h", "--help"]}}


def profile_option(default=None):
    # no short form: `fk RF -0.16pi ...` must not read "-p" out of a number
    return typer.Option(default, "--profile", help=PROFILE_HELP + " Or set SPIDERCAL_PROFILE.", metavar="PROFILE",
                        envvar="SPIDERCAL_PROFILE", show_envvar=False)


def profile_argument():
    """The profile as a positional argument (``reach myspider``), for commands that also take
    ``--profile`` (:func:`one_profile` joins the two)."""
    return typer.Argument(None, metavar="[PROFILE]", help=PROFILE_HELP + " Same as --profile.", show_default=False)


def one_profile(positional: str | None, option: str | None) -> str | None:
    """The profile a command was given, as an argument or as ``--profile`` (not two different ones)."""
    if positional is not None and option is not None and positional != option:
        raise BadInput(f"--profile: two profiles given ({positional} and {option}); give one")
    return positional if positional is not None else option


def output_path(path, option: str):
    """``path`` if a file can be written there; else :class:`BadInput` (exit 2) naming the
    option and why — before anything is planned or moved."""
    import os
    from pathlib import Path

    from ..errors import BadInput

    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    if path.is_dir():
        raise BadInput(f"{option}: {path} is a folder; give a file name in it")
    if not folder.exists():
        raise BadInput(f"{option}: {folder} does not exist (make it first, or write somewhere else)")
    if not folder.is_dir():
        raise BadInput(f"{option}: {folder} is not a folder")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise BadInput(f"{option}: cannot write into {folder} (permission denied)")
    return path


_Console = None


def _console_class():
    """A rich Console that shows every control character of the text it prints as its escape
    (:func:`~spidercal.untrusted.escaped`): the last guard, behind each command escaping the
    values it shows, so that nothing from a file or a device can drive the terminal. Only
    text is escaped: the styles and the cursor moves rich itself writes are left alone."""
    global _Console
    if _Console is None:
        from rich.console import Console
        from rich.segment import Segment

        from ..untrusted import escaped

        class EscapingConsole(Console):
            def _render_buffer(self, buffer):
                return super()._render_buffer(
                    segment if segment.control or segment.text.isprintable()
                    else Segment(escaped(segment.text, newlines=True), segment.style, segment.control)
                    for segment in buffer)

        _Console = EscapingConsole
    return _Console


def console(stderr: bool = False):
    """A rich console; plain text when the output is not a terminal; every control character
    in what it prints shown as an escape (``\\x1b``)."""
    Console = _console_class()

    # markup off: paths and messages may hold [brackets]; styling is built with Text
    # soft_wrap: lines are never hard-wrapped (a long path must stay whole); tables are
    # laid out for the terminal's width, or 100 columns when writing to a file or pipe
    return Console(
        stderr=stderr,
        highlight=False,
        markup=False,
        emoji=False,
        soft_wrap=True,
        width=None if sys.stdout.isatty() else 100,
    )


def quantity(text: str, dimension: str, option: str, default_unit: str, example: str | None = None) -> float:
    """Parse a command-line value with an optional unit; :class:`BadInput` (exit 2) names the option.

    A plain number takes ``default_unit`` (``"cm"``, ``"rad"`` or ``"deg"``); ``example``
    replaces the usual examples in the message (``e.g. 15deg or 0.3rad``).
    """
    factor = {"cm": 1.0, "rad": 1.0, "deg": math.pi / 180.0}[default_unit]
    try:
        value = parse_quantity(text, dimension, default_factor=factor)
    except ExpressionError as exc:
        if example is None:
            example = "e.g. 15deg or 0.3rad" if dimension == ANGLE else "e.g. 20cm or 0.2m"
        raise BadInput(f"{option}: {exc} ({example}; a plain number is in {default_unit})") from None
    if not math.isfinite(value):
        raise BadInput(f"{option}: {text!r} is not a finite number")
    return value


def angle(text: str, option: str, default_unit: str = "rad", example: str | None = None) -> float:
    return quantity(text, ANGLE, option, default_unit, example)


def length(text: str, option: str) -> float:
    return quantity(text, LENGTH, option, "cm")


def write_walk_files(profile, walk, trace, plot, mode: str = "walk") -> None:
    """A walk's (or a drive's) ``--trace`` and ``--plot``, each when asked for (None: not)."""
    if trace is not None:
        from ..gait.trace import write_trace

        write_trace(trace, profile, walk, mode=mode)
    if plot is not None:
        from ..gait.plot import plot_walk

        plot_walk(plot, profile, walk)
