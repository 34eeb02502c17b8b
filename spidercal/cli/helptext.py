"""How `--help` reads: plain words, not Python's types.

typer renders arguments as ``{servo}``, values as ``<str>`` or ``<list[Path]>`` and
cuts the command list with ``...``. These classes lay the help out the way a
person reads a man page — ``SERVO``, ``[PATH]...``, ``--port PORT``, ``--at ANGLE``
— and give the command list one whole line per command. They are installed on
every command in one place (:func:`install`), so a new command gets them too.
"""

from __future__ import annotations

from pathlib import Path

from typer.core import TyperCommand, TyperGroup

#: what a value of an option is, where its name alone does not say it
METAVARS = {
    "--port": "PORT",
    "--baud": "BAUD",
    "--device-number": "N",
    "--state": "FILE",
    "--to": "ANGLE",
    "--by": "ANGLE",
    "--us": "US",
    "--at": "ANGLE",
    "--at-us": "US",
    "--speed": "RAD/S",
    "--dx": "LENGTH",
    "--dz": "LENGTH",
    "--phi": "ANGLE",
    "--pose": "POSE",
    "--gait": "GAIT",
    "--order": "ORDER",
    "--trace": "FILE",
    "--plot": "FILE",
    "--animate": "FILE",
    "--servo": "SERVO",
    "--format": "FORMAT",
    "--output": "FILE",
    "-o": "FILE",
    "--from": "PROFILE",
    "--log": "FILE",
    "--channels": "N",
}

_TYPE_WORDS = {int: "N", float: "NUMBER", str: "TEXT", Path: "PATH"}


def _annotation(param):
    descriptor = getattr(param, "type_descriptor", None)
    return getattr(descriptor, "annotation", None)


def _element(annotation):
    from typing import get_args, get_origin

    if get_origin(annotation) in (list, tuple):
        args = [a for a in get_args(annotation) if a is not Ellipsis]
        return args[0] if args else str
    return annotation


def param_choices(param) -> list[str] | None:
    choices = getattr(getattr(param, "type", None), "choices", None) or \
        getattr(getattr(param, "type_descriptor", None), "choices", None)
    if not choices:
        return None
    return [getattr(c, "value", c) for c in choices]


def value_word(param) -> str:
    """The word that stands for an option's value: ``PORT``, ``ANGLE``, ``zero|direction``."""
    if param.metavar:
        return param.metavar
    for opt in param.opts:
        if opt in METAVARS:
            return METAVARS[opt]
    choices = param_choices(param)
    if choices:
        return "|".join(str(c) for c in choices)
    return _TYPE_WORDS.get(_element(_annotation(param)), "VALUE")


def argument_word(param) -> str:
    """``SERVO``, ``[PATH]...``: the usage form of a positional argument."""
    name = param.metavar or (param.name or "arg").upper()
    # a metavar written with its brackets ("[PROFILE]", "[SERVO]..."): the word inside
    name = name.removesuffix("...")
    if name.startswith("[") and name.endswith("]"):
        name = name[1:-1]
    repeated = param.nargs != 1
    if not param.required:
        name = f"[{name}]"
    return name + ("..." if repeated else "")


def _extras(param, ctx) -> str:
    parts = []
    if getattr(param, "show_default", False) and param.default not in (None, False, (), []) \
            and not getattr(param, "is_flag", False):
        default = getattr(param.default, "value", param.default)
        parts.append(f"default: {default}")
    return f"  [{'; '.join(parts)}]" if parts else ""


def _complete_servo(ctx, param, incomplete: str):
    servos = [f"{leg}.{j}" for leg in ("RF", "RB", "LF", "LB") for j in (1, 2, 3)]
    return [s for s in servos if s.lower().startswith(incomplete.lower())]


def _complete_backend(ctx, param, incomplete: str):
    from ..backends import backend_names

    return [n for n in backend_names() if n.startswith(incomplete)]


def _complete_profile(ctx, param, incomplete: str):
    """Bundled profile names, and the *.yaml / *.yml files where the user is typing."""
    import glob

    from ..profile import bundled_profiles

    found = [n for n in bundled_profiles() if n.startswith(incomplete)]
    found += sorted(glob.glob(incomplete + "*.yaml") + glob.glob(incomplete + "*.yml") + glob.glob(incomplete + "*/"))
    return found


#: shell completion of values, by parameter name (``--install-completion`` sets it up)
COMPLETIONS = {"servo": _complete_servo, "servos": _complete_servo, "backend": _complete_backend,
               "profile": _complete_profile, "profile_opt": _complete_profile, "source": _complete_profile}


class Command(TyperCommand):
    """A spidercal command: man-page usage and help, one whole line in the command list."""

    def get_params(self, ctx):
        params = super().get_params(ctx)
        for param in params:
            complete = COMPLETIONS.get(param.name or "")
            if complete is not None and getattr(param, "_custom_shell_complete", None) is None:
                param._custom_shell_complete = complete
        return params

    def collect_usage_pieces(self, ctx):
        pieces = [self.options_metavar] if self.options_metavar else []
        pieces += [argument_word(p) for p in self.get_params(ctx) if p.param_type_name == "argument"]
        return pieces

    def format_options(self, ctx, formatter) -> None:
        arguments, options = [], []
        for param in self.get_params(ctx):
            if getattr(param, "hidden", False):
                continue
            if param.param_type_name == "argument":
                arguments.append((argument_word(param), (param.help or "") + _extras(param, ctx)))
            elif param.param_type_name == "option":
                names = ", ".join(sorted(param.opts, key=lambda o: len(o) - len(o.lstrip("-"))))
                if param.secondary_opts:
                    names += " / " + ", ".join(param.secondary_opts)
                if not (param.is_flag or param.count):
                    names += f" {value_word(param)}"
                    if param.multiple:
                        names += " (repeatable)" if "repeatable" not in (param.help or "") else ""
                options.append((names, (param.help or "") + _extras(param, ctx)))
        if arguments:
            with formatter.section("Arguments"):
                formatter.write_dl(arguments)
        if options:
            with formatter.section("Options"):
                formatter.write_dl(options)

    def format_epilog(self, ctx, formatter) -> None:
        # the epilog holds examples: kept as written (indented command lines), not rewrapped
        if self.epilog:
            formatter.write_paragraph()
            for line in self.epilog.strip("\n").splitlines():
                indent = "" if line.endswith(":") and not line.startswith(" ") else "  "
                formatter.write(f"{indent}{line}\n" if line.strip() else "\n")

    def get_short_help_str(self, limit: int = 45) -> str:
        return short_help(self)


#: the top-level command list in the order a person meets them: check a profile, bring
#: the robot up and calibrate it, walk it (typer would list the groups last)
ORDER = ("validate", "profile", "reach", "fk", "ik", "ports", "emulate", "status", "jog", "record", "calibrate",
         "stand", "home", "relax", "walk", "drive", "trace", "export", "sim")


class Group(TyperGroup):
    """A group of commands (``profile``, ``sim``) with the same help layout."""

    def list_commands(self, ctx):
        names = list(super().list_commands(ctx))
        if ctx.parent is not None:  # a group's own commands stay in their order
            return names
        rank = {name: k for k, name in enumerate(ORDER)}
        return sorted(names, key=lambda n: (rank.get(n, len(ORDER)), names.index(n)))

    def collect_usage_pieces(self, ctx):
        return [self.options_metavar or "[OPTIONS]", "COMMAND [ARGS]..."]

    def format_commands(self, ctx, formatter) -> None:
        rows = []
        for name in self.list_commands(ctx):
            cmd = self.get_command(ctx, name)
            if cmd is not None and not cmd.hidden:
                rows.append((name, short_help(cmd)))
        if rows:
            with formatter.section("Commands"):
                formatter.write_dl(rows)

    def format_epilog(self, ctx, formatter) -> None:
        Command.format_epilog(self, ctx, formatter)

    def get_short_help_str(self, limit: int = 45) -> str:
        return short_help(self)


#: the command list's line for each command (what it is for, in the robot's words)
SHORT = {
    "validate": "Check profiles: structure, servo travel, reach sectors, stance.",
    "ports": "List serial ports, marking the servo controllers.",
    "emulate": "A virtual Maestro or SSC-32 on a pseudo-terminal.",
    "status": "All twelve servos: targets, read-back positions, limits, errors.",
    "jog": "Move one servo (live view with the keys, or --to/--by/--us).",
    "record": "Record a servo's zero, a limit or its direction into the profile.",
    "stand": "Stand: every foot at its sector centre on the ground.",
    "home": "Every joint at its zero (q = 0), to check a calibration by eye.",
    "relax": "Pulses off: the servos go limp.",
    "walk": "Walk a move and a turn as a crawl (--dx, --dz cm; --phi degrees).",
    "drive": "Drive the crawl live: keyboard, a command file, or a program (--input -).",
    "trace": "Walk traces as MCAP, for Foxglove and ROS 2 (trace convert).",
    "fk": "Forward kinematics: joint angles to a foot position.",
    "ik": "Inverse kinematics: a foot position to joint angles.",
    "reach": "The reach sector each leg can serve, against the profile's.",
    "calibrate": "Calibrate servo by servo: channel, direction, zero, limits.",
    "profile": "Show, compare, create and restore profiles.",
    "export": "The robot as a model file: URDF (ROS 2, Foxglove) or MJCF (MuJoCo).",
    "sim": "The robot in a physics simulator (MuJoCo).",
}


def short_help(cmd) -> str:
    """The command list's line: the command's own short help, else its help's first sentence."""
    if cmd.short_help:
        return cmd.short_help.strip()
    if cmd.name in SHORT:
        return SHORT[cmd.name]
    text = " ".join((cmd.help or "").split("\n\n")[0].split())
    for end in (". ", ": "):
        if end in text:
            text = text.split(end)[0]
    return text.rstrip(".")


#: examples at the end of each command's --help, as a person would type them
EXAMPLES = {
    "validate": """\
spidercal validate                          # the bundled reference robot
spidercal validate myspider.yaml --strict   # warnings fail too
spidercal validate profiles/ -f github      # every profile, as CI annotations""",
    "ports": """\
spidercal ports""",
    "emulate": """\
spidercal emulate maestro                   # prints /dev/pts/N; Ctrl-C stops it
spidercal emulate ssc32 --log ssc32.log""",
    "status": """\
spidercal status --backend maestro --port /dev/ttyACM0
spidercal status --watch                    # live, Ctrl-C leaves
spidercal status --json""",
    "jog": """\
spidercal jog RF.2                          # the live view (keys below)
spidercal jog RF.2 --to 10deg
spidercal jog lb.tibia --by -0.05 --backend maestro --port /dev/ttyACM0
spidercal jog RB.1 --us 1500""",
    "record": """\
spidercal record RF.2 zero --profile myspider.yaml
spidercal record RF.2 negative-limit --at -40deg --profile myspider.yaml
spidercal record LB.3 direction --profile myspider.yaml""",
    "stand": """\
spidercal stand --backend maestro --port /dev/ttyACM0""",
    "home": """\
spidercal home --profile myspider.yaml""",
    "relax": """\
spidercal relax                             # every servo
spidercal relax RF.2 RF.3""",
    "drive": """\
spidercal drive                             # the keyboard: arrows, , . turn, space stop, q quit
spidercal drive --input moves.jsonl --trace drive.jsonl
echo '{"vz": 10}' | spidercal drive --input -   # one command from a program, then stop
spidercal drive --input moves.jsonl --backend sim --fast""",
    "walk": """\
spidercal walk --dx 20 --dz 10 --phi 30     # 20 cm right, 10 forward, turning 30° right
spidercal walk --dz 50 --plan               # the plan only: nothing moves
spidercal walk --phi 360 --plot turn.png --trace turn.jsonl
spidercal walk --dz 20 --trace walk.mcap    # for Foxglove / ROS 2 (spidercal[ros])
spidercal walk --dz 0.3m --backend sim --fast
spidercal walk --dz 5m --engine drive      # moves at once, a step at a time""",
    "trace": """\
spidercal walk --dz 20 --trace walk.mcap    # MCAP straight from the walk
spidercal trace convert walk.jsonl walk.mcap""",
    "trace convert": """\
spidercal trace convert walk.jsonl walk.mcap    # then open walk.mcap in Foxglove
ros2 bag play -s mcap walk.mcap                 # ROS 2: /joint_states and /tf""",
    "fk": """\
spidercal fk RF 0.1 -0.3 0.2                # θ1 θ2 θ3 in rad
spidercal fk LB 10deg -20deg 45deg --json""",
    "ik": """\
spidercal ik RF 12 -8 10                    # x y z in cm, body frame
spidercal ik LF 120mm -8cm 0.1m --json""",
    "reach": """\
spidercal reach
spidercal reach myspider.yaml""",
    "calibrate": """\
spidercal calibrate --profile myspider.yaml --backend maestro --port /dev/ttyACM0
spidercal calibrate --servo RF.2 --servo RF.3   # only these two
spidercal calibrate --restart                   # forget an unfinished pass""",
    "profile": """\
spidercal profile new myspider
spidercal profile show myspider.yaml""",
    "profile show": """\
spidercal profile show
spidercal profile show myspider.yaml""",
    "profile new": """\
spidercal profile new myspider              # writes myspider.yaml from the reference
spidercal profile new robots/v2 --from myspider.yaml""",
    "profile list": """\
spidercal profile list""",
    "profile diff": """\
spidercal profile diff komaromi-2022 myspider.yaml
spidercal profile diff myspider.yaml.bak myspider.yaml --json""",
    "profile restore": """\
spidercal profile restore myspider.yaml     # shows the change, asks first
spidercal profile restore myspider.yaml --yes""",
    "export": """\
spidercal export urdf -o robot.urdf
spidercal export mjcf myspider.yaml -o robot.xml""",
    "export urdf": """\
spidercal export urdf -o robot.urdf                       # the bundled reference robot
spidercal export urdf myspider.yaml -o myspider.urdf
spidercal export urdf --profile myspider.yaml > robot.urdf   # to standard output""",
    "export mjcf": """\
spidercal export mjcf -o robot.xml
spidercal export mjcf myspider.yaml --foot-radius 5mm --friction 0.8 -o robot.xml""",
    "sim": """\
spidercal sim export -o robot.xml
spidercal walk --dz 20 --backend sim""",
    "sim export": """\
spidercal sim export myspider.yaml -o robot.xml""",
}


def install(app, prefix: str = "") -> None:
    """Use :class:`Command` / :class:`Group` for every command of ``app`` and its groups
    (a command that chose its own class, a subclass of :class:`Command`, keeps it)."""
    def plain(cls) -> bool:  # typer's default, not a class somebody chose
        return cls is None or cls in (TyperCommand, TyperGroup) or not isinstance(cls, type)

    def examples(path: str, info) -> None:
        if path in EXAMPLES and not info.epilog:
            info.epilog = "Examples:\n" + EXAMPLES[path]

    if plain(app.info.cls):
        app.info.cls = Group
    for info in app.registered_commands:
        if plain(info.cls):
            info.cls = Command
        examples(f"{prefix}{info.name}", info)
    for group in app.registered_groups:
        if plain(group.cls):
            group.cls = Group
        examples(f"{prefix}{group.name}", group)
        if group.typer_instance is not None:
            install(group.typer_instance, prefix=f"{prefix}{group.name} ")
