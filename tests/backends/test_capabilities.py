"""What a backend can do is declared on it (issue 19): callers ask ``Backend``'s attributes,
never ``hasattr`` or the backend's name, so a third party's backend behaves as its
declarations say."""

from __future__ import annotations

import re
from pathlib import Path

import spidercal
from spidercal.backends import backend_class
from spidercal.backends.base import Backend

PACKAGE = Path(spidercal.__file__).parent
#: where a backend is probed or told apart by its name, outside the backends' own modules
PROBES = re.compile(r"(hasattr|getattr)\([^)]*\b(backend|device)\b|\bbackend\.name\s*[!=]=|"
                    r"\b(rig_options|o)\.backend\s*(not in|in|[!=]=)")


def test_no_caller_probes_a_backend_or_switches_on_its_name():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.parts[0] in ("backends", "sim"):
            continue  # a backend's own module may know itself
        for k, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
            if PROBES.search(line):
                found.append(f"{rel}:{k}: {line.strip()}")
    assert not found, "\n".join(found)


def test_the_probe_finds_what_it_looks_for():
    for line in ('if hasattr(rig.backend, "hold"):', 'if self.rig.backend.name == "dry-run":',
                 'if fast and rig_options.backend not in ("dry-run", "sim"):', 'report = getattr(rig.backend, "report", None)'):
        assert PROBES.search(line), line


class ThirdParty(Backend):
    """A backend that declares nothing beyond the abstract methods (and skips Backend.__init__)."""

    name = "third"

    def __init__(self):  # noqa: D107 - deliberately no super().__init__()
        self.channels = 12

    def connect(self):
        return "third party"

    def set_targets(self, targets, duration=None):
        pass

    def set_speed(self, channel, us_per_s):
        pass

    def positions(self, channels):
        return {ch: 1500.0 for ch in channels}

    def moving(self):
        return False


def test_a_backend_that_declares_nothing_gets_the_defaults():
    b = ThirdParty()
    assert (b.simulated, b.keeps_time, b.starts_afresh, b.state_elsewhere, b.line_checked) == (False, True, False, False, True)
    assert b.error_names == () and b.where == "" and b.report() is None and b.persist is False
    b.notes.append("x")
    assert b.notes == ["x"] and ThirdParty().notes == []  # its own list, not one shared by the class
    b.connect()
    b.connected = True
    b.ask([1])
    assert b.answer() == {}  # a checked line: liveness only


def test_the_built_ins_declare_what_they_are():
    dry, sim, maestro, ssc32 = (backend_class(n) for n in ("dry-run", "sim", "maestro", "ssc32"))
    assert dry.simulated and dry.state_elsewhere and dry.keeps_time and not dry.starts_afresh
    assert sim.simulated and not sim.keeps_time and sim.starts_afresh
    assert not maestro.simulated and maestro.error_names[1] == "serial overrun error" and maestro.line_checked
    assert not ssc32.simulated and not ssc32.line_checked and ssc32.error_names == ()
