"""The backend options on the command line: one RigOptions for the seven commands that
drive servos, and `emulate maestro` / `emulate ssc32` each with only its own options.

In-process (``main([...])``); nothing here opens a real port or serves a real pty."""

from __future__ import annotations

import pytest

from spidercal.cli import app, main
from spidercal.cli.rigopts import BACKEND_HELP, RigOptions, with_rig_options

RIG_COMMANDS = ["jog", "record", "stand", "home", "relax", "walk", "calibrate", "status"]


@pytest.fixture(autouse=True)
def clean_env(monkeypatch, tmp_path):
    for name in ("SPIDERCAL_BACKEND", "SPIDERCAL_PORT", "SPIDERCAL_STATE", "SPIDERCAL_DEBUG", "SPIDERCAL_PROFILE"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))


def click_command(*path: str):
    import typer.main

    command = typer.main.get_command(app)
    for name in path:
        command = command.get_command(command.make_context("spidercal", ["--help"], resilient_parsing=True), name)
    return command


# --- RigOptions ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", RIG_COMMANDS)
def test_every_command_that_drives_servos_declares_the_same_backend_options(name):
    params = {p.name: p for p in click_command(name).params}
    backend, port = params["backend"], params["port"]
    assert backend.opts == ["--backend", "-b"] and backend.default == "dry-run"
    assert backend.envvar == "SPIDERCAL_BACKEND" and backend.help == BACKEND_HELP + " Or set SPIDERCAL_BACKEND."
    assert port.opts == ["--port"] and port.envvar == "SPIDERCAL_PORT" and port.default is None
    assert port.help == "Serial port or URL: /dev/ttyACM0, COM3, socket://host:port, a pty. Or set SPIDERCAL_PORT."
    assert params["baud"].help == "Baud rate. Default: the profile's controller.baud."
    assert params["device_number"].opts == ["--device-number"]
    assert params["state"].help == "dry-run: the state file (default ~/.local/state/spidercal/dry-run.json)."
    assert not params["backend"].show_envvar and not params["port"].show_envvar
    # the bundle itself and the context it reads are no options
    assert "rig_options" not in params and not any(p.startswith("rig_options") for p in params)
    # after the command's own options, in this order, as before
    assert list(params)[-5:] == ["backend", "port", "baud", "device_number", "state"]


def test_the_backend_options_reach_the_command(tmp_path, capsys):
    state = tmp_path / "mine.json"
    assert main(["stand", "--state", str(state)]) == 0
    assert state.exists()
    assert f"state in {state}" in capsys.readouterr().out


def test_an_option_the_backend_does_not_take_is_exit_2(capsys):
    assert main(["stand", "--port", "/dev/ttyACM0"]) == 2
    assert capsys.readouterr().err == (
        "spidercal: error: --port: --backend dry-run does not take it (--port is the serial port of a maestro "
        "or ssc32 controller)\n")
    # refused before any port is opened: this one does not exist, which would be exit 3
    assert main(["relax", "--backend", "ssc32", "--port", "/dev/spidercal-no-such-port", "--device-number", "3"]) == 2
    assert capsys.readouterr().err.startswith("spidercal: error: --device-number: --backend ssc32 does not take it")
    assert main(["walk", "--dz", "1", "--fast", "--backend", "sim", "--state", "x.json"]) == 2
    assert capsys.readouterr().err.startswith("spidercal: error: --state: --backend sim does not take it")


def test_spidercal_port_is_a_default_for_the_backends_that_take_one(monkeypatch, capsys):
    monkeypatch.setenv("SPIDERCAL_PORT", "/dev/spidercal-no-such-port")
    assert main(["stand"]) == 0  # the dry run has no port: the variable is not its business
    capsys.readouterr()
    assert main(["stand", "--backend", "maestro"]) == 3  # the Maestro does: it tries that one
    assert "/dev/spidercal-no-such-port: no such port" in capsys.readouterr().err


def test_spidercal_backend_sets_the_backend(monkeypatch, capsys):
    monkeypatch.setenv("SPIDERCAL_BACKEND", "maestro")
    assert main(["relax"]) == 2
    assert capsys.readouterr().err == "spidercal: error: --port is needed with --backend maestro (spidercal ports lists the ports)\n"


def test_with_rig_options_wants_one_rig_options_parameter():
    def no_bundle(speed: float = 1.0) -> None:
        pass

    with pytest.raises(TypeError, match="one parameter defaulting to RigOptions"):
        with_rig_options(no_bundle)

    def clash(port: str = "", rig_options: RigOptions = RigOptions()) -> None:
        pass

    with pytest.raises(TypeError, match="port clash with the backend options"):
        with_rig_options(clash)


def test_the_decorated_command_gets_one_bundle():
    seen = []

    def command(speed: float = 1.0, rig_options: RigOptions = RigOptions()) -> None:
        seen.append((speed, rig_options))

    run = with_rig_options(command)
    run(speed=2.0, backend="maestro", port="/dev/ttyACM0", baud=None, device_number=12, state=None)
    assert seen == [(2.0, RigOptions("maestro", "/dev/ttyACM0", None, 12, None))]


# --- emulate ------------------------------------------------------------------------------

MAESTRO_OPTIONS = ["--channels", "--device-number", "--min-us", "--max-us", "--serial-mode", "--crc",
                   "--serial-timeout", "--lie-position", "--freeze-after"]


@pytest.fixture
def served(monkeypatch):
    """emulate's serve_pty, replaced: it records the emulator and says a path is ready."""
    from spidercal.backends import emulators

    emulators_served = []

    def serve_pty(emulator, on_ready, stop_event, log=None):
        emulators_served.append(emulator)
        on_ready("/dev/pts/spidercal-test")

    monkeypatch.setattr(emulators, "serve_pty", serve_pty)
    return emulators_served


def help_of(capsys, *args: str) -> str:
    assert main([*args, "--help"]) == 0
    return capsys.readouterr().out


def test_emulate_ssc32_help_shows_only_its_own_options(capsys):
    text = help_of(capsys, "emulate", "ssc32")
    for option in ("--echo", "--drop-every", "--log"):
        assert option in text
    for option in MAESTRO_OPTIONS:
        assert option not in text
    assert "Maestro" not in text


def test_emulate_maestro_help_shows_the_maestro_options(capsys):
    text = help_of(capsys, "emulate", "maestro")
    for option in MAESTRO_OPTIONS + ["--echo", "--drop-every", "--log"]:
        assert option in text
    listing = help_of(capsys, "emulate")
    assert "maestro" in listing and "ssc32" in listing


@pytest.mark.parametrize("option", MAESTRO_OPTIONS)
def test_a_maestro_option_given_to_emulate_ssc32_is_exit_2(option, capsys, served):
    args = ["emulate", "ssc32", option] + ([] if option == "--crc" else ["12"])
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"spidercal: error: {option}: emulate ssc32 does not take it, it is a Maestro option")
    assert err.count("\n") == 1
    assert served == []  # nothing was served


def test_emulate_ssc32_says_why_it_has_no_channels_option(capsys):
    assert main(["emulate", "ssc32", "--channels", "12"]) == 2
    assert capsys.readouterr().err.rstrip().endswith("; an SSC-32 has 32 channels")


def test_emulate_maestro_serves_what_it_was_told(capsys, served):
    from spidercal.backends.emulators import MaestroEmulator

    assert main(["emulate", "maestro", "--channels", "18", "--device-number", "5", "--crc"]) == 0
    (emu,) = served
    assert isinstance(emu, MaestroEmulator)
    assert (len(emu.channels_state), emu.device_number, emu.crc) == (18, 5, True)
    out = capsys.readouterr().out
    assert out.splitlines()[0] == "/dev/pts/spidercal-test"
    assert "--backend maestro --port /dev/pts/spidercal-test" in out


def test_emulate_ssc32_serves_an_ssc32_behind_the_line_faults(capsys, served, tmp_path):
    from spidercal.backends.emulators import Echo, Lossy, Ssc32Emulator

    log = tmp_path / "ssc32.log"
    assert main(["emulate", "ssc32", "--echo", "--drop-every", "3", "--log", str(log)]) == 0
    (emu,) = served
    assert isinstance(emu, Echo) and isinstance(emu.emulator, Lossy) and emu.emulator.every == 3
    assert isinstance(emu.emulator.emulator, Ssc32Emulator)
    assert "--backend ssc32 --port /dev/pts/spidercal-test" in capsys.readouterr().out
    assert log.exists()


@pytest.mark.parametrize("args, message", [
    (["emulate", "ssc32", "--drop-every", "1"], "--drop-every: must be 2 or more, got 1"),
    (["emulate", "maestro", "--channels", "7"], "--channels: a Maestro has 6, 12, 18 or 24 channels, not 7"),
    (["emulate", "maestro", "--lie-position", "x"], "--lie-position: 'x' is not CH:US or CH:US:N (e.g. 0:2150)"),
    (["emulate", "maestro", "--serial-mode", "usb"], "emulate maestro: serial mode must be one of"),
    (["emulate", "maestro", "--log", "/nonexistent-spidercal-dir/x.log"], "--log: /nonexistent-spidercal-dir does not exist"),
])
def test_emulate_bad_values_are_exit_2(args, message, capsys, served):
    assert main(args) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"spidercal: error: {message}"), err
    assert served == []


def test_emulate_without_a_controller_lists_both(capsys):
    rc = main(["emulate"])
    out = capsys.readouterr()
    assert rc == 2  # click's no_args_is_help: usage, as for `spidercal profile`
    assert "maestro" in out.out + out.err and "ssc32" in out.out + out.err
