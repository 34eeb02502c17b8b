"""Profiles that cannot hurt: random and hostile files end in a line, never a crash (issue 10).

The mutation operators are the benchmark's (``python -m benchmarks.fuzz``, 5 000+ mutants,
the figure in the README); here hypothesis drives a few hundred per run. Bounds are
generous (this machine is shared): what they catch is an explosion (the 42 s alias bomb,
the 12.7 s history), not a slow day.
"""

from __future__ import annotations

import random
import time

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from benchmarks.fuzz import check_one, mutate
from spidercal.errors import ProfileError
from spidercal.profile import resolve_profile
from spidercal.profile.load import parse_profile

BASE = resolve_profile(None).read_text(encoding="utf-8")
BOUND = 10.0  # s: far above the ≤ 2 s the benchmark holds to, far below the explosions


@settings(max_examples=250, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_a_mutant_is_refused_with_a_line_or_checked_never_a_crash(seed):
    text = mutate(BASE, random.Random(seed))
    kind, seconds, detail = check_one(text)
    assert kind != "failure", f"{detail}\n--- the mutant:\n{text}"
    assert seconds < BOUND


def refused(text: str) -> list[str]:
    started = time.perf_counter()
    with pytest.raises(ProfileError) as info:
        parse_profile(text, "bad.yaml")
    assert time.perf_counter() - started < BOUND
    problems = [str(p) for p in info.value.problems]
    assert all(p.startswith("bad.yaml:") and p.split(":")[1].isdigit() for p in problems), problems
    return problems


@pytest.mark.parametrize("text, expected", [
    # an alias bomb (7 kB that expand to gigabytes) and a billion laughs: refused, not expanded
    ("a: &a [" + ",".join(["x"] * 9) + "]\n" + "".join(
        f"{chr(98 + k)}: &{chr(98 + k)} [" + ",".join([f"*{chr(97 + k)}"] * 9) + "]\n" for k in range(9)), "the anchor &a is not allowed"),
    ("lol: &lol [" + ",".join(["lol"] * 10) + "]\nlol2: [" + ",".join(["*lol"] * 10) + "]\n", "the alias *lol is not allowed"),
    ("a: &a [*a]\n", "the anchor &a is not allowed"),
    ("spidercal: 1\nname: " + "[" * 500 + "]" * 500 + "\n", "nested more than 24 levels deep"),
    ("spidercal: 1\nname: " + "{a: " * 3000 + "1" + "}" * 3000 + "\n", "nested more than 24 levels deep"),
    ("spidercal: 1\nname:\n" + "".join("  " * k + f"k{k}:\n" for k in range(1, 40)) + "\n", "nested more than 24 levels deep"),
    ("spidercal: 1\nname: " + "9" * 4301 + "\n", "a number of 4301 digits"),
    ("spidercal: 1\nname: !!bool x\n", "the tag !!bool is not allowed"),
    ("spidercal: 1\nname: !!int 1.5\n", "the tag !!int is not allowed"),
    ("spidercal: 1\nname: !!timestamp 1\n", "the tag !!timestamp is not allowed"),
    ("spidercal: 1\nname: x\n" + "#" * 1_000_001 + "\n", "more than a profile may be"),
    ("", "the file is empty"),
])
def test_hostile_files_are_refused_quickly_with_a_line(text, expected):
    problems = refused(text)
    assert any(expected in p for p in problems), problems


def test_a_long_expression_is_refused_not_a_recursion_error():
    text = BASE.replace("d1: 3.22", "d1: " + "(" * 300 + "1" + ")" * 300, 1)
    assert any("an expression of 601 characters" in p for p in refused(text))


def test_a_megabyte_of_history_reads_and_validates_within_the_bound():
    from spidercal.validation import validate_profile

    entry = ('  - when: "2026-12-14T07:55:07Z"\n    what: "legs.RF.joints[1].assembly_offset"\n'
             "    old: 0.02\n    new: 0.05\n    note: re-seated\n")
    text = BASE.replace("history: []", "history:\n" + entry * 7000)
    assert 0.8e6 < len(text) < 1e6
    started = time.perf_counter()
    profile = parse_profile(text, "long.yaml")
    report = validate_profile(profile, "long.yaml")
    assert time.perf_counter() - started < BOUND
    assert len(profile.history) == 7000 and not report.errors


def test_one_bad_file_never_stops_a_folder(tmp_path, capsys):
    from spidercal.cli import main

    (tmp_path / "a-good.yaml").write_text(BASE, encoding="utf-8")
    (tmp_path / "b-bomb.yaml").write_text("spidercal: 1\nname: &a [*a]\n", encoding="utf-8")
    (tmp_path / "c-empty-limit.yaml").write_text(BASE.replace("positive_limit: 0.34pi+0.02", "positive_limit:", 1), encoding="utf-8")
    (tmp_path / "d-good.yaml").write_text(BASE, encoding="utf-8")
    code = main(["validate", str(tmp_path)])
    out = capsys.readouterr().out
    assert code == 2
    assert out.count("VALID") >= 2  # both good files reported, after and before the bad ones
    assert "b-bomb.yaml:2: name: the anchor &a is not allowed in a profile" in out
    # an empty limit is not "absent": it would have widened RF.2 to the servo's edge
    assert "c-empty-limit.yaml" in out and "positive_limit is empty: give it a value (leave the key out for its default)" in out
