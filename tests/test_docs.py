"""The project's own reference (issue 19, item 6): docs/reference.md exists, everything the
README and the reference cite is in the repository, every ``docs/reference.md#anchor`` the
README and the code cite is a heading of it, nothing cites a SPEC the project does not ship,
and the reference's Profile fields list exactly the keys the profile loader reads, with the
model's defaults.

Each check is a function of a tree (``root``), so that the last tests can show it failing on
a deliberately broken copy."""

from __future__ import annotations

import ast
import dataclasses
import math
import re
import shutil
from pathlib import Path

import pytest

from spidercal.profile import model
from spidercal.units import evaluate

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = Path("docs") / "reference.md"
LOADER = Path("spidercal") / "profile" / "load.py"

#: the Profile fields subsections, by heading, and the loader's field table each documents
SECTIONS = ("top level", "servo", "controller", "body", "gait", "legs", "joints", "history")


# --- markdown --------------------------------------------------------------------------------

def _outside_fences(text: str) -> list[str]:
    """The lines of ``text`` outside fenced code blocks."""
    lines, fenced = [], False
    for line in text.splitlines():
        if line.lstrip().startswith("```"):
            fenced = not fenced
        elif not fenced:
            lines.append(line)
    return lines


def headings(text: str) -> list[tuple[int, str]]:
    """(level, text) of every markdown heading outside code blocks."""
    out = []
    for line in _outside_fences(text):
        m = re.match(r"^(#{1,6})\s+(.*?)\s*#*\s*$", line)
        if m:
            out.append((len(m.group(1)), m.group(2)))
    return out


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces → '-'."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading's anchor, a repeated one with GitHub's -1, -2 … too."""
    seen: dict[str, int] = {}
    out = set()
    for _, h in headings(text):
        s = slug(h)
        out.add(s if s not in seen else f"{s}-{seen[s]}")
        seen[s] = seen.get(s, 0) + 1
    return out


_LINK = re.compile(r"\]\(([^)\s]+)\)")
_URL = re.compile(r"\b[a-z][a-z0-9+.-]*://\S+")


def cited_paths(text: str, where: Path, root: Path) -> list[tuple[str, Path]]:
    """(as written, resolved) of every ``docs/…`` or ``*.md`` path ``text`` cites: link targets
    relative to the file's folder ``where``, paths in the text relative to the repository."""
    out = []
    for target in _LINK.findall(text):
        path = target.split("#")[0]
        if path and not _URL.match(target) and not target.startswith("mailto:"):
            out.append((target, (where / path)))
    bare = _URL.sub(" ", _LINK.sub("]", text))
    for token in re.findall(r"[\w./-]+", bare):
        token = token.rstrip(".")
        if token.startswith("docs/") or (token.endswith(".md") and token != ".md"):
            out.append((token, root / token))
    return out


# --- the checks, each on a tree --------------------------------------------------------------

def missing_paths(root: Path) -> list[str]:
    """Paths the README or the reference cite that the tree does not hold."""
    out = []
    for doc in (Path("README.md"), REFERENCE):
        text = (root / doc).read_text(encoding="utf-8")
        for written, path in cited_paths(text, (root / doc).parent, root):
            if not path.exists():
                out.append(f"{doc}: {written}")
    return out


def _code_files(root: Path) -> list[Path]:
    return sorted(p for p in (root / "spidercal").rglob("*") if p.is_file() and "__pycache__" not in p.parts)


def _read(path: Path) -> str:
    return path.read_text(encoding="utf-8", errors="replace")


def bad_anchors(root: Path) -> list[str]:
    """``docs/reference.md#x`` (and ``docs/reference.md, Heading``) citations in the README and
    the code, and the reference's own ``(#x)`` links, that name no heading of the reference."""
    reference = (root / REFERENCE).read_text(encoding="utf-8")
    known = anchors(reference)
    titles = [h.lower() for _, h in headings(reference)]
    out = []
    for path in [root / "README.md", root / REFERENCE] + _code_files(root):
        text = _read(path)
        name = path.relative_to(root)
        for a in re.findall(r"docs/reference\.md#([\w-]+)", text):
            if a not in known:
                out.append(f"{name}: #{a}")
        for title in re.findall(r"docs/reference\.md, ([A-Z][^)\n;:]*)", text):
            if not any(t.startswith(title.strip().lower()) for t in titles):
                out.append(f"{name}: {title.strip()!r}")
        if path == root / REFERENCE:
            out += [f"{name}: #{a}" for a in re.findall(r"\]\(#([\w-]+)\)", text) if a not in known]
    return out


def spec_citations(root: Path) -> list[str]:
    """Lines of the README or of any file under spidercal/ that cite "SPEC"."""
    out = []
    for path in [root / "README.md"] + _code_files(root):
        for n, line in enumerate(_read(path).splitlines(), 1):
            if re.search(r"\bSPEC\b", line):
                out.append(f"{path.relative_to(root)}:{n}: {line.strip()}")
    return out


def _keys(table: ast.Dict) -> list[str]:
    return [k.value for k in table.keys if isinstance(k, ast.Constant) and isinstance(k.value, str)]


def loader_fields(root: Path) -> dict[str, list[str]]:
    """The keys the profile loader reads, per section: its field tables, read from the source
    of ``parse_profile`` (they are local to it)."""
    tree = ast.parse((root / LOADER).read_text(encoding="utf-8"))
    parse = next(n for n in ast.walk(tree) if isinstance(n, ast.FunctionDef) and n.name == "parse_profile")
    tables = {}
    for n in ast.walk(parse):
        target = n.target if isinstance(n, ast.AnnAssign) else n.targets[0] if isinstance(n, ast.Assign) else None
        if isinstance(target, ast.Name) and target.id.endswith("_fields") and isinstance(n.value, ast.Dict):
            tables[target.id] = n.value
    top = tables["top_fields"]
    out = {"top level": _keys(top), "legs": _keys(tables["leg_fields"]),
           "joints": _keys(tables["joint_fields"]), "history": _keys(tables["entry_fields"])}
    for key, value in zip(top.keys, top.values):
        convert = value.elts[0] if isinstance(value, ast.Tuple) else None
        if isinstance(convert, ast.Call) and getattr(convert.func, "id", None) == "section":
            arg = convert.args[0]
            out[key.value] = _keys(arg if isinstance(arg, ast.Dict) else tables[arg.id])
    return out


def profile_tables(root: Path) -> dict[str, dict[str, list[str]]]:
    """Per subsection of the reference's Profile fields: key → the cells of its table row."""
    lines = _outside_fences((root / REFERENCE).read_text(encoding="utf-8"))
    out: dict[str, dict[str, list[str]]] = {}
    inside, section = False, None
    for line in lines:
        if line.startswith("## "):
            inside, section = line[3:].strip() == "Profile fields", None
        elif inside and line.startswith("### "):
            section = line[4:].strip().lower()
            out[section] = {}
        elif inside and section and line.startswith("| `"):
            cells = [c.strip() for c in line.strip().strip("|").split("|")]
            out[section][cells[0].strip("`")] = cells[1:]
    return out


def undocumented_keys(root: Path) -> list[str]:
    """Loader keys the Profile fields tables do not list, and listed keys the loader does not read."""
    fields, tables = loader_fields(root), profile_tables(root)
    out = []
    for section in SECTIONS:
        have = tables.get(section)
        if have is None:
            out.append(f"no Profile fields subsection '### {section}'")
            continue
        out += [f"{section}: {k} is not in the reference" for k in fields.get(section, []) if k not in have]
        out += [f"{section}: {k} is not a key the loader reads" for k in have if k not in fields.get(section, [])]
    return out


_DEFAULTS = {"servo": model.ServoSpec, "gait": model.Gait, "body": model.Body, "joints": model.Joint}


def wrong_defaults(root: Path) -> list[str]:
    """Defaults in the servo, gait, body and joints tables that differ from the model's."""
    out = []
    tables = profile_tables(root)
    for section, cls in _DEFAULTS.items():
        for f in dataclasses.fields(cls):
            row = tables.get(section, {}).get(f.name)
            if row is None or f.default is dataclasses.MISSING or f.default is None:
                continue
            cell = row[2].strip("`")  # unit, required, default, …
            if isinstance(f.default, str):
                ok = cell == f.default
            else:
                try:
                    ok = math.isclose(evaluate(cell).value, float(f.default), rel_tol=1e-9)
                except ValueError:
                    ok = False
            if not ok:
                out.append(f"{section}.{f.name}: the reference says {cell!r}, the model {f.default!r}")
    return out


# --- the repository ---------------------------------------------------------------------------

def test_the_reference_has_its_sections():
    titles = [h for level, h in headings((ROOT / REFERENCE).read_text(encoding="utf-8")) if level == 2]
    for want in ("Body frame and names", "Calibration chain", "Profile fields", "Exit codes",
                 "Trace format (JSON Lines)", "Traces in MCAP", "Drive input", "What every tick keeps"):
        assert want in titles


def test_every_path_cited_exists():
    assert missing_paths(ROOT) == []


def test_every_anchor_cited_is_a_heading():
    assert bad_anchors(ROOT) == []


def test_nothing_cites_a_spec():
    assert spec_citations(ROOT) == []


def test_the_loader_tables_are_found():
    fields = loader_fields(ROOT)
    assert set(fields) == set(SECTIONS)
    assert fields["servo"] == list(model.SERVO_KEYS)
    assert {"crc", "type"} <= set(fields["controller"]) and "spidercal" in fields["top level"]


def test_every_profile_key_is_in_the_reference():
    assert undocumented_keys(ROOT) == []


def test_the_reference_gives_the_models_defaults():
    assert wrong_defaults(ROOT) == []


# --- and each check fails where it should -------------------------------------------------------

@pytest.fixture
def tree(tmp_path) -> Path:
    """A copy of what the checks read: the README, docs/ and spidercal/ (no caches)."""
    shutil.copy(ROOT / "README.md", tmp_path / "README.md")
    shutil.copytree(ROOT / "docs", tmp_path / "docs")
    shutil.copytree(ROOT / "spidercal", tmp_path / "spidercal", ignore=shutil.ignore_patterns("__pycache__"))
    for folder in ("benchmarks", "profiles"):  # cited by the README; only their names matter
        shutil.copytree(ROOT / folder, tmp_path / folder, ignore=shutil.ignore_patterns("__pycache__"))
    return tmp_path


def _edit(path: Path, old: str, new: str) -> None:
    text = path.read_text(encoding="utf-8")
    assert old in text, old
    path.write_text(text.replace(old, new, 1), encoding="utf-8")


def test_the_copy_passes(tree):
    assert missing_paths(tree) == bad_anchors(tree) == spec_citations(tree) == []
    assert undocumented_keys(tree) == wrong_defaults(tree) == []


def test_a_missing_file_is_found(tree):
    (tree / "docs" / "walk.gif").unlink()
    _edit(tree / REFERENCE, "The [README](../README.md)", "The [README](../READ-ME.md)")
    assert missing_paths(tree) == ["README.md: docs/walk.gif", "docs/reference.md: ../READ-ME.md"]


def test_a_stale_anchor_is_found(tree):
    _edit(tree / REFERENCE, "## Exit codes", "## Exit statuses")
    _edit(tree / "spidercal" / "kinematics.py", "docs/reference.md#calibration-chain)",
          "docs/reference.md#calibration)")
    _edit(tree / "spidercal" / "robot.py", "(docs/reference.md#body-frame-and-names)",
          "(docs/reference.md, Body axes)")
    _edit(tree / REFERENCE, "(see [gait](#gait))", "(see [gait](#gait-fields))")
    found = bad_anchors(tree)
    assert "README.md: #exit-codes" in found and "spidercal/cli/__init__.py: #exit-codes" in found
    assert "spidercal/kinematics.py: #calibration" in found
    assert "spidercal/robot.py: 'Body axes'" in found and "docs/reference.md: #gait-fields" in found


def test_a_spec_citation_is_found(tree):
    _edit(tree / "spidercal" / "gait" / "zmp.py", "(docs/reference.md#what-every-tick-keeps)", "(SPEC §6)")
    _edit(tree / "README.md", "## Quick start", "## Quick start (SPEC §0)")
    found = spec_citations(tree)
    assert [f.split(":")[0] for f in found] == ["README.md", "spidercal/gait/zmp.py"]
    assert all("SPEC §" in f for f in found)


def test_an_undocumented_key_is_found(tree):
    _edit(tree / LOADER, '"crc": (r.boolean, None),', '"crc": (r.boolean, None),\n                    "parity": (r.text, None),')
    _edit(tree / REFERENCE, "| `foot_radius` |", "| `foot_size` |")
    _edit(tree / REFERENCE, "### history", "### changes")
    assert undocumented_keys(tree) == [
        "controller: parity is not in the reference",
        "body: foot_radius is not in the reference",
        "body: foot_size is not a key the loader reads",
        "no Profile fields subsection '### history'",
    ]


def test_a_wrong_default_is_found(tree):
    _edit(tree / REFERENCE, "| `max_load` | share | no | 0.95 |", "| `max_load` | share | no | 0.9 |")
    _edit(tree / REFERENCE, "| `phi_op` | rad (angle) | no | `90deg` |", "| `phi_op` | rad (angle) | no | `80deg` |")
    assert [w.split(":")[0] for w in wrong_defaults(tree)] == ["servo.max_load", "gait.phi_op"]
