"""The parts every backend shares through the base class and the registry: the lifecycle
guard, building from a command's options (and refusing the ones a backend does not take),
and plugins from the ``spidercal.backends`` entry-point group, broken ones included.

The lifecycle runs over the registry itself (``BACKENDS``): a backend added to it without
a way to open it here fails :func:`test_every_registered_backend_is_covered`. The serial
backends talk to the emulators over a pseudo-terminal, as in ``test_contract``.
"""

from __future__ import annotations

import importlib.metadata
import re
import sys

import pytest

from spidercal.backends import BACKENDS, backend_class, backend_for, backend_names
from spidercal.backends.base import Backend
from spidercal.backends.emulators import MaestroEmulator, Ssc32Emulator, start_pty_thread
from spidercal.errors import BadInput, DeviceError

NO_PTY = sys.platform == "win32"

#: every guarded method, with arguments that would be fine on a connected backend
CALLS = {
    "set_targets": ({0: 1500.0},),
    "set_speed": (0, 250.0),
    "set_acceleration": (0, 1000.0),
    "positions": ([0],),
    "moving": (),
    "errors": (),
    "check": (),
    "relax": ([0],),
    "home": (),
    "ask": ([0],),
    "answer": (),
}


#: how each registered backend is opened here: the options backend_for gets
OPENERS = {
    "dry-run": lambda tmp_path, serve: {"state": str(tmp_path / "dry-run.json")},
    "maestro": lambda tmp_path, serve: {"port": serve(MaestroEmulator(channels=12, min_us=500, max_us=2500))},
    "ssc32": lambda tmp_path, serve: {"port": serve(Ssc32Emulator()), "baud": 9600},
    "sim": lambda tmp_path, serve: {},
}


@pytest.fixture(params=list(BACKENDS))
def unconnected(request, reference, tmp_path, pty_servers):
    """Each registered backend, built as a command builds it, not yet connected."""
    name = request.param
    if name == "sim":
        pytest.importorskip("mujoco")
    if name not in OPENERS:
        pytest.fail(f"{name} is registered but this test does not know how to open it: add it to OPENERS")
    backend = backend_for(name, reference, **OPENERS[name](tmp_path, pty_servers))
    try:
        yield name, backend
    finally:
        backend.close()  # before the pty server stops


def test_every_registered_backend_is_covered():
    assert set(OPENERS) == set(BACKENDS)
    assert set(CALLS) == set(Backend.guarded)


def test_a_backend_refuses_every_command_before_connect_and_after_close(unconnected):
    name, backend = unconnected
    for method, args in CALLS.items():
        with pytest.raises(DeviceError) as info:
            getattr(backend, method)(*args)
        assert str(info.value) == f"{name}: not connected (connect() first)", method
    assert backend.connected is False

    text = backend.connect()
    assert backend.connected is True and text
    backend.set_targets({0: 1500.0})  # connected: it works
    assert backend.positions([0])[0] is not None
    backend.close()
    assert backend.connected is False
    for method, args in CALLS.items():
        with pytest.raises(DeviceError) as info:
            getattr(backend, method)(*args)
        assert str(info.value) == f"{name}: closed (connect() again first)", method
    backend.close()  # closing twice is harmless


def test_a_closed_dry_run_connects_again_and_carries_on(reference, tmp_path):
    backend = backend_for("dry-run", reference, state=str(tmp_path / "dry-run.json"))
    backend.connect()
    backend.set_targets({4: 1600.0})
    backend.close()
    backend.connect()
    assert backend.positions([4]) == {4: 1600.0}
    backend.close()


def test_a_connect_that_fails_leaves_it_unconnected(reference, tmp_path):
    state = tmp_path / "dry-run.json"
    state.write_text("{broken", encoding="utf-8")
    backend = backend_for("dry-run", reference, state=str(state))
    with pytest.raises(DeviceError, match="delete it"):
        backend.connect()
    with pytest.raises(DeviceError, match=r"^dry-run: not connected \(connect\(\) first\)$"):
        backend.moving()


class Minimal(Backend):
    """A third party's backend: only the abstract methods, no lifecycle code, no from_options."""

    name = "minimal"

    def __init__(self, channels: int, port: str | None = None):
        super().__init__(channels)
        self.port = port
        self.targets: dict[int, float] = {}

    def connect(self) -> str:
        # a backend may use itself while it connects (a Maestro asks Get Errors)
        self.set_targets({0: 0.0})
        return f"minimal on {self.port}"

    def set_targets(self, targets, duration=None):
        self.targets.update(targets)

    def set_speed(self, channel, us_per_s):
        pass

    def positions(self, channels):
        return {ch: self.targets.get(ch) or None for ch in channels}

    def moving(self):
        return False


def test_a_third_party_backend_gets_the_guard_without_writing_it(reference):
    backend = Minimal(12)
    with pytest.raises(DeviceError, match=r"^minimal: not connected"):
        backend.set_targets({1: 1500.0})
    with pytest.raises(DeviceError, match=r"^minimal: not connected"):
        backend.relax([1])  # the base class's own methods too
    assert backend.targets == {}  # nothing reached its code
    assert backend.connect() == "minimal on None"
    assert backend.connected is True  # set for it, though its connect() does not
    backend.relax([1])
    assert backend.targets == {0: 0.0, 1: 0.0}
    backend.close()
    with pytest.raises(DeviceError, match=r"^minimal: closed"):
        backend.moving()


# --- from_options -------------------------------------------------------------------------

REFUSED = [
    ("dry-run", {"port": "/dev/ttyACM0"}, "--port"),
    ("dry-run", {"baud": 115200}, "--baud"),
    ("dry-run", {"device_number": 12}, "--device-number"),
    ("ssc32", {"port": "/dev/ttyUSB0", "device_number": 12}, "--device-number"),
    ("ssc32", {"port": "/dev/ttyUSB0", "baud": 9600, "device_number": 1}, "--device-number"),
    ("sim", {"port": "/dev/ttyACM0"}, "--port"),
    ("sim", {"baud": 9600}, "--baud"),
    ("sim", {"device_number": 3}, "--device-number"),
    ("sim", {"state": "s.json"}, "--state"),
]


@pytest.mark.parametrize("name, options, flag", REFUSED, ids=[f"{n}-{f}" for n, _, f in REFUSED])
def test_an_option_a_backend_does_not_take_is_refused(reference, name, options, flag):
    with pytest.raises(BadInput) as info:
        backend_for(name, reference, **options)
    assert str(info.value).startswith(f"{flag}: --backend {name} does not take it (")
    assert info.value.exit_code == 2


@pytest.mark.parametrize("name", ["maestro", "ssc32"])
def test_a_serial_backend_needs_a_port(reference, name):
    with pytest.raises(BadInput, match=rf"^--port is needed with --backend {name} \(spidercal ports lists the ports\)$"):
        backend_for(name, reference)


def test_a_serial_backend_takes_state_for_where_its_targets_are_remembered(reference, tmp_path, capsys, cli_env):
    # open_rig keeps the pulses a controller was sent in targets.json beside --state
    from spidercal.cli import main

    assert backend_for("maestro", reference, port="x", state=str(tmp_path / "s.json")).url == "x"
    assert backend_for("ssc32", reference, port="x", state=str(tmp_path / "s.json")).url == "x"
    assert main(["stand", "--backend", "ssc32", "--port", "/dev/spidercal-no-such-port", "--state", str(tmp_path / "s.json")]) == 3
    assert "no such port" in capsys.readouterr().err  # not refused: it got as far as the port


def test_from_options_takes_the_profile_and_the_options(reference, tmp_path):
    c = reference.controller
    m = backend_for("maestro", reference, port="/dev/ttyACM9", device_number=7)
    assert (m.url, m.channels, m.baud, m.device_number) == ("/dev/ttyACM9", c.channel_count, c.baudrate, 7)
    assert backend_for("maestro", reference, port="x", baud=9600).baud == 9600
    s = backend_for("ssc32", reference, port="/dev/ttyUSB0")
    # the reference robot's controller is a Maestro: its baud rate is not the SSC-32's
    assert (s.channels, s.baud) == (32, 9600)
    d = backend_for("dry-run", reference, state=str(tmp_path / "s.json"))
    assert (d.channels, d.state_path) == (c.channel_count, tmp_path / "s.json")


def test_a_value_a_backend_refuses_is_bad_input_naming_it(reference):
    with pytest.raises(BadInput, match=r"^--backend maestro: --device-number must be 0–127, got 200$"):
        backend_for("maestro", reference, port="x", device_number=200)
    with pytest.raises(BadInput, match=r"^--backend ssc32: the SSC-32 runs at 9600, 38400 or 115200 baud, not 1200$"):
        backend_for("ssc32", reference, port="x", baud=1200)


def test_an_option_from_the_environment_is_a_default_not_a_mistake(reference, tmp_path):
    # SPIDERCAL_PORT set for the Maestro, then a dry run: the port is not the dry run's business
    d = backend_for("dry-run", reference, port="/dev/ttyACM0", state=str(tmp_path / "s.json"), from_environment={"port"})
    assert d.name == "dry-run"
    m = backend_for("maestro", reference, port="/dev/ttyACM0", from_environment={"port"})
    assert m.url == "/dev/ttyACM0"  # and still the port of the backends that take one


def test_backend_for_has_no_branch_on_the_name():
    import inspect

    import spidercal.backends as registry

    source = inspect.getsource(registry.backend_for)
    assert not re.search(r"name\s*==", source)


# --- plugins ------------------------------------------------------------------------------


def fake_entry_points(monkeypatch, *entries: tuple[str, str]):
    """importlib.metadata.entry_points answering ``entries`` (name, "module:attr") for our group."""
    points = [importlib.metadata.EntryPoint(name, value, "spidercal.backends") for name, value in entries]

    def entry_points(**params):
        if params.get("group") == "spidercal.backends":
            return points
        return importlib.metadata.EntryPoints(()) if hasattr(importlib.metadata, "EntryPoints") else []

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)


@pytest.fixture
def cli_env(monkeypatch, tmp_path):
    for name in ("SPIDERCAL_BACKEND", "SPIDERCAL_PORT", "SPIDERCAL_STATE", "SPIDERCAL_DEBUG"):
        monkeypatch.delenv(name, raising=False)
    monkeypatch.setenv("XDG_STATE_HOME", str(tmp_path / "state"))


def test_a_plugin_that_cannot_be_imported_is_one_line_exit_3(monkeypatch, capsys, cli_env):
    from spidercal.cli import main

    fake_entry_points(monkeypatch, ("broken", "spidercal_no_such_plugin_module:Backend"))
    with pytest.raises(DeviceError) as info:
        backend_class("broken")
    message = str(info.value)
    assert message.startswith("--backend broken: the plugin spidercal_no_such_plugin_module:Backend cannot be loaded: ")
    assert "No module named 'spidercal_no_such_plugin_module'" in message
    assert main(["relax", "--backend", "broken"]) == 3
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("spidercal: error: --backend broken: the plugin ")
    assert "Traceback" not in err


def test_a_plugin_whose_import_raises_anything_is_one_line(monkeypatch, capsys, cli_env):
    from spidercal.cli import main

    module = type(sys)("spidercal_plugin_that_raises")
    monkeypatch.setitem(sys.modules, "spidercal_plugin_that_raises", module)

    def boom(name):
        raise RuntimeError("the vendor's driver is not installed\nsecond line of detail")

    module.__getattr__ = boom
    fake_entry_points(monkeypatch, ("vendor", "spidercal_plugin_that_raises:VendorBackend"))
    assert main(["stand", "--backend", "vendor"]) == 3
    err = capsys.readouterr().err
    assert err == ("spidercal: error: --backend vendor: the plugin spidercal_plugin_that_raises:VendorBackend cannot be "
                   "loaded: the vendor's driver is not installed; fix or remove the spidercal.backends entry point vendor\n")


def test_a_plugin_that_is_not_a_class_is_refused(monkeypatch):
    fake_entry_points(monkeypatch, ("notaclass", "os.path:join"))
    with pytest.raises(DeviceError, match=r"^--backend notaclass: the plugin os.path:join is not a backend class"):
        backend_class("notaclass")


def test_a_broken_plugin_breaks_neither_help_nor_the_list_of_backends(monkeypatch, capsys, cli_env):
    from spidercal.cli import main

    fake_entry_points(monkeypatch, ("broken", "spidercal_no_such_plugin_module:Backend"))
    assert backend_names() == [*BACKENDS, "broken"]
    assert main(["--help"]) == 0
    assert main(["stand", "--help"]) == 0
    capsys.readouterr()
    assert main(["stand", "--backend", "nosuch"]) == 2
    err = capsys.readouterr().err
    assert "unknown backend 'nosuch' (known: dry-run, maestro, ssc32, sim, broken)" in err
    assert main(["stand"]) == 0  # the built-ins work as ever


def test_metadata_that_cannot_be_read_leaves_the_built_ins(monkeypatch):
    def entry_points(**params):
        raise OSError("unreadable metadata")

    monkeypatch.setattr(importlib.metadata, "entry_points", entry_points)
    assert backend_names() == list(BACKENDS)
    with pytest.raises(BadInput, match="unknown backend"):
        backend_class("anything")


def test_a_working_plugin_without_from_options_gets_the_default(monkeypatch, reference, capsys, cli_env):
    from spidercal.cli import main

    fake_entry_points(monkeypatch, ("minimal", f"{__name__}:Minimal"))
    backend = backend_for("minimal", reference, port="/dev/ttyX")
    assert isinstance(backend, Minimal)
    assert (backend.channels, backend.port) == (reference.controller.channel_count, "/dev/ttyX")
    # its constructor has no baud and no state: so it does not take them
    with pytest.raises(BadInput, match=r"^--baud: --backend minimal does not take it"):
        backend_for("minimal", reference, port="/dev/ttyX", baud=9600)
    assert main(["relax", "--backend", "minimal", "--state", "s.json"]) == 2
    assert capsys.readouterr().err.startswith("spidercal: error: --state: --backend minimal does not take it")
