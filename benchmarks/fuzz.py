"""Fuzzing the profile loader and validator with mutants of the bundled profile.

    python -m benchmarks.fuzz [N] [--seed S]

Each mutant is the bundled profile with one to three random edits — a value replaced by
something hostile or careless (huge, tiny, empty, YAML 1.1 forms, tags, aliases, deep
nesting, long expressions, odd unicode), a line deleted, doubled, swapped, re-indented or
cut, bytes inserted. Each is read and validated in this process, and must end in one of:

- **refused**: a :class:`ProfileError` whose every problem has a line;
- **checked**: a report (valid, warnings, or invalid with findings);

never an internal error (any other exception), never a problem without a line, never
more than ``TIME_BOUND`` s. Prints the counts, the slowest mutant, the peak memory, and
every failure with its mutant; exits 1 if there was one.
"""

from __future__ import annotations

import argparse
import random
import resource
import sys
import time
import traceback

TIME_BOUND = 2.0  # s per file, read and validated

HOSTILE = [
    "", "~", "null", "yes", "no", "on", "25:00", "1:30", "0x1F", "0o17", "1_000", "2022-02-30", "2026-12-14T07:00:00Z",
    "!!bool x", "!!int 1.5", "!!timestamp 1", "!!python/object/apply:os.system ['true']", "!!binary aGk=",
    "&a [*a]", "&a x", "*a", "[" * 500 + "]" * 500, "{a: " * 300 + "1" + "}" * 300, "9" * 4301, "1" * 40,
    "1.0e300", "-1.0e300", "1e-300", "1e400", ".inf", "-.inf", ".nan", "-0", "0", "-1", "1500", "0.5", "-0.5",
    "(" * 300 + "1" + ")" * 300, "-" * 300 + "1", "0.34pi+0.02", "1/0", "pi/0", "0.25pi*1e308*1e308", "45deg", "20cm",
    "3 m", "10mm", "1e3deg", "[1, 2]", "[1, 2, 3]", "[1e300, 0, 0]", "{}", "[]", "'quoted'", '"\\u0000"', "\t", "é",
    "\u2028", "?", "- x", "| block", "> folded", "#comment", "@", "%YAML 1.1", "x: y: z", "true", "false", "TRUE",
    "2", "31", "32", "-5", "1000000", "4095.75", "5000", "12", "0.0001", "100", "360deg", "-360deg", "7pi",
]


def mutate(text: str, rng: random.Random) -> str:
    """One to three random edits of ``text``."""
    lines = text.split("\n")
    for _ in range(rng.randint(1, 3)):
        if not lines:
            lines = [""]
        i = rng.randrange(len(lines))
        op = rng.random()
        line = lines[i]
        if op < 0.55 and ":" in line:
            key, _, rest = line.partition(":")
            comment = "  #" + rest.split("#", 1)[1] if "#" in rest and rng.random() < 0.5 else ""
            lines[i] = f"{key}: {rng.choice(HOSTILE)}{comment}"
        elif op < 0.65:
            del lines[i]
        elif op < 0.72:
            lines.insert(i, line)
        elif op < 0.78:
            j = rng.randrange(len(lines))
            lines[i], lines[j] = lines[j], lines[i]
        elif op < 0.84:
            lines[i] = " " * rng.choice([0, 1, 2, 3, 5, 8]) + line.lstrip()
        elif op < 0.90:
            cut = rng.randrange(len(line) + 1)
            lines[i] = line[:cut] + rng.choice(["\x00", "\x1b", "\x0c", "\ufeff", "\ud7ff", "{", "[", "'", '"', "&", "*", "!", ":"]) + line[cut:]
        elif op < 0.95:
            lines = lines[: rng.randrange(len(lines) + 1)]
        else:
            lines.insert(i, "  " * rng.randint(0, 3) + rng.choice(["- when: 2026-01-01", "extra: 1", "legs:", "joints: []", "RF: {}"]))
    return "\n".join(lines)


def check_one(text: str, name: str = "mutant.yaml") -> tuple[str, float, str]:
    """("refused" | "checked" | "failure", seconds, detail)."""
    from spidercal.errors import ProfileError
    from spidercal.profile.load import parse_profile
    from spidercal.validation import validate_profile

    started = time.perf_counter()
    try:
        try:
            profile = parse_profile(text, name)
        except ProfileError as exc:
            lineless = [str(p) for p in exc.problems if p.line is None]
            outcome = ("failure", f"problems without a line: {lineless}") if lineless else ("refused", str(exc.problems[0]))
        else:
            report = validate_profile(profile, name)
            lineless = [f.message for f in report.findings if f.line is None]
            outcome = ("failure", f"findings without a line: {lineless}") if lineless else ("checked", report.status(False))
    except Exception as exc:  # noqa: BLE001 - this is what we are looking for
        outcome = ("failure", f"internal error {type(exc).__name__}: {exc}\n{traceback.format_exc(limit=3)}")
    seconds = time.perf_counter() - started
    if outcome[0] != "failure" and seconds > TIME_BOUND:
        outcome = ("failure", f"took {seconds:.2f} s (bound {TIME_BOUND} s)")
    return outcome[0], seconds, outcome[1]


def main(argv: list[str] | None = None) -> int:
    from spidercal.profile import resolve_profile

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("n", nargs="?", type=int, default=5000)
    parser.add_argument("--seed", type=int, default=2026)
    args = parser.parse_args(argv)
    base = resolve_profile(None).read_text(encoding="utf-8")
    rng = random.Random(args.seed)
    counts = {"refused": 0, "checked": 0, "failure": 0}
    slowest = (0.0, "")
    failures = []
    started = time.perf_counter()
    for k in range(args.n):
        text = mutate(base, rng)
        kind, seconds, detail = check_one(text)
        counts[kind] += 1
        if seconds > slowest[0]:
            slowest = (seconds, detail.splitlines()[0] if detail else "")
        if kind == "failure":
            failures.append((k, detail, text))
    peak_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"{args.n} mutants of the bundled profile (seed {args.seed}) in {time.perf_counter() - started:.0f} s: "
          f"{counts['refused']} refused with a line, {counts['checked']} read and checked, {counts['failure']} failures")
    print(f"slowest {slowest[0] * 1000:.0f} ms ({slowest[1][:100]}); peak memory {peak_mb:.0f} MB")
    for k, detail, text in failures[:20]:
        print(f"--- mutant {k}: {detail}")
        print(text[:2000])
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
