"""The commands as a user runs them: exit codes, one-line errors, output worth reading."""

import json
import math
import re

import pytest

from ..conftest import edit, line_of


def no_traceback(result):
    assert "Traceback" not in result.stdout + result.stderr


def test_version_and_help(cli):
    from spidercal import __version__

    r = cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"spidercal {__version__}"
    r = cli("--help")
    assert r.returncode == 0
    for command in ("validate", "fk", "ik", "reach", "profile"):
        assert command in r.stdout
    assert "Exit codes" in r.stdout
    for sub in (["validate", "--help"], ["profile", "new", "--help"], ["ik", "--help"]):
        assert cli(*sub).returncode == 0


def test_validate_bundled_profile(cli):
    r = cli("validate")
    assert r.returncode == 0, r.stderr
    assert "VALID (2 warnings)" in r.stdout
    assert re.findall(r"^\s+(RF|RB|LF|LB)\s+100\.0%", r.stdout, re.M) == ["RF", "RB", "LF", "LB"]
    no_traceback(r)


def test_validate_strict_turns_warnings_into_failure(cli):
    r = cli("validate", "--strict")
    assert r.returncode == 1
    assert "INVALID" in r.stdout


BAD_LOAD = [
    ("syntax error", "  d2: 7.5\n", "  d2: [7.5\n", "YAML syntax error"),
    ("duplicate key", "        direction: -1\n", "        direction: -1\n        direction: 1\n", "duplicate key"),
    ("unknown key", "        assembly_offset: 0.0  ", "        asembly_offset: 0.0  ", "did you mean 'assembly_offset'?"),
    ("wrong type", "    d1: 3.22\n", "    d1: [3.22]\n", "expected a length"),
    ("nan", "    d3: 10.7593\n", "    d3: .nan\n", "NaN and infinities are not allowed"),
]

BAD_CHECK = [
    ("duplicate channel", "- channel: 5 ", "- channel: 4 ", "RB.3 uses channel 4, already used by RB.2"),
    ("direction 2", "direction: -1", "direction: 2", "RF.1: direction must be +1 or -1, got 2"),
]


@pytest.mark.parametrize("case, old, new, expected", BAD_LOAD, ids=[c[0] for c in BAD_LOAD])
def test_malformed_profiles_exit_2_with_file_and_line(cli, write_profile, reference_text, case, old, new, expected):
    text = edit(reference_text, old, new)
    path = write_profile(text)
    r = cli("validate", str(path))
    assert r.returncode == 2, r.stdout + r.stderr
    assert expected in r.stdout
    assert re.search(rf"{re.escape(str(path))}:\d+: ", r.stdout)
    no_traceback(r)
    # the same file given to another command: one message per problem on stderr, exit 2
    r = cli("fk", "RF", "0", "0", "1", "--profile", str(path))
    assert r.returncode == 2
    assert expected in r.stderr and re.search(rf"^{re.escape(str(path))}:\d+: ", r.stderr, re.M)
    no_traceback(r)


@pytest.mark.parametrize("case, old, new, expected", BAD_CHECK, ids=[c[0] for c in BAD_CHECK])
def test_invalid_profiles_exit_1_with_file_and_line(cli, write_profile, reference_text, case, old, new, expected):
    text = edit(reference_text, old, new)
    path = write_profile(text)
    r = cli("validate", str(path))
    assert r.returncode == 1
    line = line_of(text, new.strip(), occurrence=2 if case == "duplicate channel" else 1)
    assert f"{path}:{line}: " in r.stdout and expected in r.stdout
    no_traceback(r)


def test_missing_leg_and_swapped_mounts_exit_1(cli, write_profile, reference_text):
    start, end = reference_text.index("  LB:\n"), reference_text.index("history:")
    r = cli("validate", str(write_profile(reference_text[:start] + reference_text[end:], "three.yaml")))
    assert r.returncode == 1 and "leg LB is missing" in r.stdout
    rb, lf = "    mount: [5.2462, 1.285, -7.4962]", "    mount: [-5.2462, 1.285, 7.4962]"
    swapped = reference_text.replace(rb, "@").replace(lf, rb).replace("@", lf)
    r = cli("validate", str(write_profile(swapped, "swapped.yaml")))
    assert r.returncode == 1
    assert "the RB and LF mounts look swapped" in r.stdout and "the LF and RB mounts look swapped" in r.stdout


def test_validate_folder_worst_exit_code_wins(cli, tmp_path, reference_text):
    (tmp_path / "good.yaml").write_text(reference_text)
    (tmp_path / "sub").mkdir()
    (tmp_path / "sub" / "bad.yml").write_text(edit(reference_text, "direction: -1", "direction: 0"))
    (tmp_path / "ci.yaml").write_text("jobs: {}\n")  # not a profile: skipped
    r = cli("validate", str(tmp_path))
    assert r.returncode == 1
    assert "2 profiles: 1 valid, 1 invalid, 0 unreadable; skipped 1 YAML file" in r.stdout
    (tmp_path / "broken.yaml").write_text("spidercal: 1\nname: [\n")
    assert cli("validate", str(tmp_path)).returncode == 2
    r = cli("validate", str(tmp_path / "nothing-here.yaml"))
    assert r.returncode == 2 and "no such file" in r.stdout
    empty = tmp_path / "empty"
    empty.mkdir()
    r = cli("validate", str(empty))
    assert r.returncode == 2 and "no spidercal profiles in this folder" in r.stderr


def test_validate_json_document(cli, write_profile, reference_text):
    bad = write_profile(edit(reference_text, "r_reach: 7.0", "r_reach: 12.0"), "big.yaml")
    r = cli("validate", "--format", "json", str(bad), "komaromi-2022.yaml", cwd=None)
    assert r.returncode == 2  # the second path does not exist here
    doc = json.loads(r.stdout)
    assert doc["spidercal_validate"] == 1 and doc["exit_code"] == 2 and doc["strict"] is False
    first, second = doc["profiles"]
    assert first["status"] == "invalid" and second["status"] == "unreadable"
    assert first["reach"]["LF"]["coverage"] < 100
    assert first["reach"]["LF"]["worst_margin"] is None  # unreachable: no finite margin
    assert set(first["reach"]["RF"]["margins"]) == {"RF.1", "RF.2", "RF.3"}
    assert {"severity", "check", "path", "line", "message"} <= set(first["findings"][0])
    assert first["stance"]["required_margin"] == 1.0 and len(first["stance"]["lifts"]) == 4


def test_validate_github_annotations(cli, write_profile, reference_text):
    text = edit(reference_text, "direction: -1", "direction: 2")
    path = write_profile(text)
    r = cli("validate", "--format", "github", str(path))
    assert r.returncode == 1
    line = line_of(text, "direction: 2")
    assert (
        f"::error file={path},line={line},title=spidercal structure::legs.RF.joints[0].direction: "
        "RF.1: direction must be +1 or -1, got 2"
    ) in r.stdout.splitlines()
    r = cli("validate", "--format", "github")
    assert r.returncode == 0
    lines = r.stdout.splitlines()
    assert any(l.startswith("::warning file=") and ",line=" in l and "title=spidercal geometry" in l for l in lines)
    assert lines[-1].endswith("komaromi-2022.yaml: valid (0 errors, 2 warnings)")
    r = cli("validate", "--format", "github", "--strict")
    assert r.returncode == 1 and r.stdout.count("::error ") == 2


def test_fk_and_ik_json_round_trip(cli, reference_path):
    r = cli("fk", "RF", "0.25pi", "-0.16pi", "0.5pi", "--json")
    assert r.returncode == 0, r.stderr
    fk = json.loads(r.stdout)
    assert fk["leg"] == "RF" and len(fk["theta"]) == 3 and len(fk["foot"]) == 3
    x, y, z = (repr(v) for v in fk["foot"])
    r = cli("ik", "rf", x, y, z, "--json")
    assert r.returncode == 0, r.stderr
    ik = json.loads(r.stdout)
    assert ik["leg"] == "RF"
    assert max(abs(a - b) for a, b in zip(ik["theta"], fk["theta"])) < 1e-9
    # and the foot fk printed is where eq. (2.1) of the thesis, written out in the test, puts it
    import yaml

    from .test_bringup import foot_tip

    doc = yaml.safe_load(reference_path.read_text(encoding="utf-8"))
    assert foot_tip(doc["legs"]["RF"], fk["theta"]) == pytest.approx(fk["foot"], abs=1e-9)
    assert fk["theta"] == pytest.approx([0.25 * math.pi, -0.16 * math.pi, 0.5 * math.pi], abs=1e-12)


def test_ik_text_shows_the_calibration_chain(cli, reference_path):
    import yaml

    from .test_bringup import OFFSETS, facts, foot_tip

    r = cli("ik", "LB", "-13", "-6", "-15")
    assert r.returncode == 0, r.stderr
    first, header, *rows = r.stdout.splitlines()
    m = re.fullmatch(r"LB θ = \(([-+]\d+\.\d{6}), ([-+]\d+\.\d{6}), ([-+]\d+\.\d{6})\) rad", first.strip())
    assert m, first
    theta = [float(v) for v in m.groups()]
    # the printed θ puts the foot where it was asked: eq. (2.1) of the thesis, written out in the test
    doc = yaml.safe_load(reference_path.read_text(encoding="utf-8"))
    assert foot_tip(doc["legs"]["LB"], theta) == pytest.approx([-13, -6, -15], abs=1e-4)
    assert header.split() == ["servo", "θ", "q", "σ", "µs", "limits", "(q)"]
    assert [row.split()[0] for row in rows] == ["LB.1", "LB.2", "LB.3"]
    for j, row in enumerate(rows, start=1):
        f = facts(reference_path, "LB", j)
        name, th, q, sigma, us, lo, _, hi = row.split()
        want_q = theta[j - 1] - OFFSETS["LB"][j - 1]  # θ = offset + q (the calibration chain (docs/reference.md))
        lower, upper = f.limits()
        # printed to 4 decimals (µs to 1), from θ printed to 6
        assert (float(th), float(q), float(sigma)) == pytest.approx((theta[j - 1], want_q, f.sigma(want_q)), abs=6e-5), row
        assert float(us) == pytest.approx(f.us(want_q), abs=0.05 + f.us_per_rad * 1e-6), row
        assert (float(lo), float(hi)) == pytest.approx((lower, upper), abs=5e-5), row


@pytest.mark.parametrize(
    "args, code, message",
    [
        (["ik", "RF", "40", "0", "0"], 1, "RF cannot reach (+40.00, +0.00, +0.00) cm: beyond the leg's full extension"),
        (["ik", "RF", "3", "-6", "22"], 1, "only past its limits: RF.1 q -0.9084 rad is below negative_limit -0.7854"),
        (["ik", "RF", "1", "2", "3deg"], 2, "Z: '3deg' is an angle, expected a length"),
        (["fk", "RX", "1", "2", "3"], 2, "unknown leg 'RX'"),
        (["fk", "RF", "1", "2", "nan"], 2, "T3:"),
        (["fk", "RF", "1", "2"], 2, "fk: T3 is missing"),
        (["fk", "RF", "0", "0", "1", "--profile", "nope"], 2, "no bundled profile of that name"),
        (["validate", "--format", "xml"], 2, "xml"),
    ],
)
def test_bad_input_is_one_clear_line(cli, args, code, message):
    r = cli(*args)
    assert r.returncode == code, r.stdout + r.stderr
    assert message in r.stderr
    no_traceback(r)


def test_debug_shows_the_traceback(cli, tmp_path):
    missing = str(tmp_path / "missing.yaml")
    r = cli("profile", "show", missing)
    assert r.returncode == 2 and "no such file" in r.stderr
    no_traceback(r)
    r = cli("--debug", "profile", "show", missing)
    assert "Traceback" in r.stderr and "ProfileError" in r.stderr


def test_reach_reports_the_largest_sector(cli):
    r = cli("reach")
    assert r.returncode == 0, r.stderr
    assert "the profile asks for r 8.8–15.8 cm" in r.stdout
    assert "all four legs serve r_off 7.80" in r.stdout
    assert len(re.findall(r"yes, \d+\.\d+ in / \d+\.\d+ out", r.stdout)) == 4


def test_profile_new_show_and_refusal(cli, tmp_path):
    r = cli("profile", "new", "myspider", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    path = tmp_path / "myspider.yaml"
    text = path.read_text()
    assert "name: myspider" in text and "created from komaromi-2022" in text
    assert cli("validate", str(path)).returncode == 0
    before = path.read_bytes()
    r = cli("profile", "new", "myspider", cwd=tmp_path)
    assert r.returncode == 1 and "already exists" in r.stderr
    assert path.read_bytes() == before
    r = cli("profile", "new", "copy.yaml", "--from", str(path), cwd=tmp_path)
    assert r.returncode == 0
    r = cli("profile", "show", str(tmp_path / "copy.yaml"), "--deg")
    assert r.returncode == 0
    assert "RB.1" in r.stdout and "-45.00°" in r.stdout and "history" in r.stdout


def test_profile_list(cli):
    r = cli("profile", "list")
    assert r.returncode == 0 and "komaromi-2022 (default)" in r.stdout
