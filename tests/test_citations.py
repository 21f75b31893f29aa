"""Citations in docstrings and comments resolve inside the repository.

Rules, checked on every docstring and comment of ``fwctl/``, ``tests/`` and ``experiments/``
(Python files, and the comments of their TOML files) and on the text of ``docs/*.md``:

* every cited Markdown file (``docs/x8.md``, ``README.md``, ...) exists, relative to the repository root;
* every cited section exists in that file: ``docs/conventions.md section 4.3`` (also ``sections 4.5-4.10``,
  ``sections 2.4 and 5.8``) names a numbered heading, an anchor
  (``docs/conventions.md#43-rotational-dynamics-and-the-gamma-terms``) a heading's GitHub anchor; a bare file
  name counts as a citation when a section or anchor follows it or it names one of the documents that used to
  live outside the repository (an output file such as ``report.md`` is not a citation);
* the relative links between the documents of ``docs/`` resolve;
* nothing cites a document outside the repository: no ``shared/`` reference path and no absolute path;
* a seed lecture note ("seed" followed by its three-digit number) is cited only together with a ``docs/`` path
  in the same docstring or comment block, since the seeds themselves are not in the repository
  (docs/seed-notes.md section 1 describes them).
"""

from __future__ import annotations

import ast
import io
import math
import re
import tokenize
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCANNED_DIRS = ("fwctl", "tests", "experiments")

#: A cited Markdown path, an optional anchor, and an optional "section(s) N[.M]..." list after it.
_NUM = r"\d+(?:\.\d+)*"
CITATION = re.compile(
    r"(?P<path>(?<![\w/.-])(?:[\w.-]+/)*[\w.-]+\.md)\b"
    r"(?:#(?P<anchor>[\w.-]+))?"
    rf"(?:,?[ \t]*\n?[ \t#]*(?:sections?|sec\.)[ \t]*\n?[ \t#]*(?P<sections>{_NUM}(?:[ \t]*(?:-|,|and)[ \t]*{_NUM})*))?"
)
SEED = re.compile(r"\bseeds?\s+00\d", re.IGNORECASE)
OUTSIDE = re.compile(r"(?<![\w.])(?:/work/|/home/|/Users/|/tmp/|[A-Za-z]:\\)|\bshared/(?:reference|seeds)\b")
HEADING = re.compile(r"^(#{1,6})\s+(.+?)\s*#*\s*$", re.MULTILINE)
MD_LINK = re.compile(r"\]\((?P<path>[\w./-]+\.md)(?:#(?P<anchor>[\w.-]+))?\)")
#: Documents that fwctl once cited from outside the repository; their content now lives in docs/.
OUTSIDE_DOCUMENTS = frozenset({"seed-errata.md", "aerosonde.md", "protocol.md", "protocol-turbulence.md", "STYLE.md"})


@dataclass(frozen=True)
class Unit:
    """One docstring, comment block or document: the citation rules apply to each as a whole."""

    path: Path
    line: int
    text: str


def _slug(heading: str) -> str:
    """GitHub's anchor for a Markdown heading: lower case, punctuation dropped, spaces to hyphens."""
    s = re.sub(r"[`*_\[\]()]", "", heading.strip().lower())
    s = re.sub(r"[^\w\- ]", "", s)
    return s.replace(" ", "-")


@cache
def headings(md: Path) -> tuple[frozenset[str], frozenset[str]]:
    """(section numbers, anchors) of a Markdown file's headings."""
    numbers, anchors = set(), set()
    for m in HEADING.finditer(md.read_text(encoding="utf-8")):
        title = m.group(2)
        anchors.add(_slug(title))
        if num := re.match(rf"({_NUM})\.?\s", title):
            numbers.add(num.group(1))
    return frozenset(numbers), frozenset(anchors)


def _section_list(spec: str) -> list[str]:
    return re.findall(_NUM, spec)


def check_unit(unit: Unit, root: Path = ROOT) -> list[str]:
    """Every problem with the citations of one docstring, comment block or document."""
    where = f"{unit.path.relative_to(root) if unit.path.is_relative_to(root) else unit.path}:{unit.line}"
    problems: list[str] = []
    docs_cited = False
    cited: list[tuple[Path, str, str | None, str | None]] = []
    for m in CITATION.finditer(unit.text):
        rel, anchor, spec = m.group("path"), m.group("anchor"), m.group("sections")
        first = rel.split("/")[0]
        if "/" in rel:
            if not (root / first).is_dir():
                continue  # a placeholder such as out_dir/report.md, or an outside path (flagged below)
        elif not (anchor or spec or rel in OUTSIDE_DOCUMENTS or (root / rel).is_file()):
            continue  # a bare file name that is not cited (an output file such as report.md)
        docs_cited = docs_cited or rel.startswith("docs/")
        cited.append((root / rel, rel, anchor, spec))
    if unit.path.suffix == ".md":
        for m in MD_LINK.finditer(unit.text):
            cited.append((unit.path.parent / m.group("path"), m.group("path"), m.group("anchor"), None))
    for target, rel, anchor, spec in cited:
        if not target.is_file():
            problems.append(f"{where}: cites {rel}, which is not a file of the repository")
            continue
        numbers, anchors = headings(target)
        if anchor and anchor not in anchors:
            problems.append(f"{where}: {rel} has no heading with anchor #{anchor}")
        for num in _section_list(spec or ""):
            if num not in numbers:
                problems.append(f"{where}: {rel} has no section {num}")
    for m in OUTSIDE.finditer(unit.text):
        problems.append(f"{where}: cites a path outside the repository ({m.group(0)!r}...)")
    if SEED.search(unit.text) and not docs_cited:
        problems.append(f"{where}: cites a seed document without a docs/ path (docs/seed-notes.md)")
    return problems


def _python_units(path: Path) -> list[Unit]:
    source = path.read_text(encoding="utf-8")
    units = [
        Unit(path, node.lineno, node.value.value)
        for node in ast.walk(ast.parse(source))
        if isinstance(node, ast.Expr) and isinstance(node.value, ast.Constant) and isinstance(node.value.value, str)
    ]
    block: list[str] = []
    start = last = -2
    for tok in tokenize.generate_tokens(io.StringIO(source).readline):
        if tok.type != tokenize.COMMENT:
            continue
        row = tok.start[0]
        if row != last + 1 and block:
            units.append(Unit(path, start, "\n".join(block)))
            block = []
        if not block:
            start = row
        block.append(tok.string)
        last = row
    if block:
        units.append(Unit(path, start, "\n".join(block)))
    return units


def _toml_comment(line: str) -> str:
    """The comment part of one TOML line ('' if none): text after a ``#`` that is outside a string."""
    quote = None
    for i, ch in enumerate(line):
        if quote:
            quote = None if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            return line[i:]
    return ""


def _toml_units(path: Path) -> list[Unit]:
    units: list[Unit] = []
    block: list[str] = []
    start = 0
    for i, line in enumerate(path.read_text(encoding="utf-8").splitlines(), 1):
        comment = _toml_comment(line)
        if comment and line.lstrip().startswith("#"):
            start = start if block else i
            block.append(comment)
            continue
        if block:
            units.append(Unit(path, start, "\n".join(block)))
            block = []
        if comment:
            units.append(Unit(path, i, comment))
    if block:
        units.append(Unit(path, start, "\n".join(block)))
    return units


def scanned_units(root: Path = ROOT) -> list[Unit]:
    """Every docstring and comment block of the scanned packages, and every document of docs/."""
    units: list[Unit] = []
    for d in SCANNED_DIRS:
        base = root / d
        if not base.is_dir():
            continue
        for path in sorted(base.rglob("*.py")):
            units += _python_units(path)
        for path in sorted(base.rglob("*.toml")):
            units += _toml_units(path)
    for path in sorted((root / "docs").glob("*.md")):
        units.append(Unit(path, 1, path.read_text(encoding="utf-8")))
    return units


def test_every_citation_resolves() -> None:
    units = scanned_units()
    assert len(units) > 1000, "the scan found too few docstrings and comments: is the repository layout intact?"
    problems = [p for u in units for p in check_unit(u)]
    assert not problems, "unresolved citations:\n" + "\n".join(problems)


def test_docs_cover_the_cited_subjects() -> None:
    """The four documents exist, have numbered sections, and the README lists each of them."""
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    for name, sections in {
        "conventions.md": {"1", "4.3", "5.2", "6.1", "7", "8.2"},
        "seed-notes.md": {"2.7", "3.6", "3.7", "4.10", "5", "6.1", "6.2", "6.3", "6.4"},
        "aerosonde.md": {"2", "4"},
        "x8.md": {"1", "3", "4.1", "9", "10", "13.4"},
    }.items():
        numbers, _ = headings(ROOT / "docs" / name)
        assert sections <= numbers, (name, sorted(sections - numbers))
        assert f"docs/{name}" in readme, f"README.md does not list docs/{name}"


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("docs/conventions.md section 4.3", None),
        ("docs/seed-notes.md sections 4.5-4.10 and 6.2", None),
        ("docs/x8.md\n    section 13.4: the argument shift", None),
        ("# docs/seed-notes.md\n# section 6.2 (the drag sign)", None),
        ("docs/conventions.md#43-rotational-dynamics-and-the-gamma-terms", None),
        ("seed 001 eq 120 (docs/seed-notes.md section 3.5)", None),
        ("docs/conventions.md section 42", "has no section 42"),
        ("docs/seed-notes.md sections 4.5-4.99", "has no section 4.99"),
        ("docs/conventions.md#no-such-heading", "no heading with anchor"),
        ("docs/no-such-file.md section 1", "not a file of the repository"),
        ("protocol.md section 4", "not a file of the repository"),
        ("as seed-errata.md notes", "not a file of the repository"),
        ("writes report.md and out_dir/summary.md", None),
        ("see " + "shared/" + "reference/x8/protocol.md", "outside the repository"),
        ("read " + "/wo" + "rk/notes.txt", "outside the repository"),
        ("Seed " + "002 eq. 37", "without a docs/ path"),
    ],
)
def test_checker_accepts_good_and_rejects_broken_citations(text: str, expected: str | None) -> None:
    problems = check_unit(Unit(ROOT / "x.py", 1, text))
    if expected is None:
        assert problems == []
    else:
        assert any(expected in p for p in problems), problems


def test_python_and_toml_units_are_docstrings_and_comments_only(tmp_path: Path) -> None:
    py = tmp_path / "m.py"
    py.write_text('"""Doc."""\nX = "/wo" "rk/data"  # a comment\n# second\n# block\n\ny = 1  # alone\n')
    texts = [u.text for u in _python_units(py)]
    assert texts == ["Doc.", "# a comment\n# second\n# block", "# alone"]
    toml = tmp_path / "a.toml"
    toml.write_text('# head\n# more\nname = "x # not a comment"  # tail\n')
    assert [u.text for u in _toml_units(toml)] == ["# head\n# more", "# tail"]


# -- the numbers of docs/ agree with the aircraft files ---------------------------------------------------------

DATA = ROOT / "fwctl" / "data"
_NUMBER = r"(?<![\w.^])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\d/])"


def _toml_values(name: str) -> dict[str, float]:
    """Every numeric entry of an aircraft file, by key (keys are unique across its sections)."""
    import tomllib

    out: dict[str, float] = {}
    for section in tomllib.loads((DATA / f"{name}.toml").read_text(encoding="utf-8")).values():
        if isinstance(section, dict):
            out.update({k: float(v) for k, v in section.items() if type(v) in (int, float)})
    return out


def _toml_key(doc_name: str, aliases: dict[str, str]) -> str:
    """The aircraft-file key of a coefficient as the documents write it (``C_L_alpha`` -> ``CL_alpha``)."""
    if doc_name in aliases:
        return aliases[doc_name]
    key = re.sub(r"^C_([LDmYln])_?(?=0$)", r"C\1", doc_name)  # C_L_0, C_L0 -> CL0
    return re.sub(r"^C_([LDmYln])_", r"C\1_", key)  # C_L_alpha -> CL_alpha


def test_aerosonde_doc_agrees_with_its_file() -> None:
    """Every ``name = number`` of docs/aerosonde.md section 2 equals the shipped file's value."""
    text = (ROOT / "docs" / "aerosonde.md").read_text(encoding="utf-8")
    section = text[text.index("## 2. Parameters") : text.index("## 3.")]
    pairs = re.findall(rf"`([A-Za-z_0-9]+) = (?:[^`]*= )?({_NUMBER})", section)
    values = _toml_values("aerosonde")
    aliases = {"M": "stall_M", "alpha_0": "stall_alpha0"}
    derived = {"AR"}
    checked = 0
    for name, value in pairs:
        if name in derived:
            continue
        key = _toml_key(name, aliases)
        assert key in values, f"docs/aerosonde.md names {name} ({key}), which the aircraft file does not have"
        assert values[key] == pytest.approx(float(value), rel=1e-12, abs=0.0), (name, values[key], value)
        checked += 1
    assert checked >= 50, checked


def test_x8_doc_agrees_with_its_file() -> None:
    """Every value of the table of docs/x8.md section 1 equals the shipped file's value."""
    text = (ROOT / "docs" / "x8.md").read_text(encoding="utf-8")
    table = text[text.index("## 1. Aircraft") : text.index("## 2.")]
    values = _toml_values("x8")
    aliases = {
        "mass": "m", "S_wing": "S", "M": "stall_M", "a_0": "stall_alpha0",
        "C_D_delta_e": "CD_delta_e2",  # PyFly's elevator drag is quadratic (docs/x8.md section 3)
    }  # fmt: skip
    checked = 0
    for row in table.splitlines():
        cells = [c.strip() for c in row.strip("|").split("|")]
        if len(cells) != 3 or not cells[0].startswith("`"):
            continue
        names = re.findall(r"`([A-Za-z_0-9]+)`", cells[0])
        numbers = re.findall(_NUMBER, cells[1])[: len(names)]
        assert len(numbers) == len(names), row
        for name, value in zip(names, numbers, strict=True):
            key = _toml_key(name, aliases)
            assert key in values, f"docs/x8.md names {name} ({key}), which the aircraft file does not have"
            assert values[key] == float(value), (name, values[key], value)
            checked += 1
    # The values given in the prose: the unused linear drag law (kept for the airspeed TF) and the environment.
    prose = {"C_D_0": "CD0", "C_D_alpha1": "CD_alpha", "rho": "rho", "g": "g"}
    for name, value in re.findall(rf"`([A-Za-z_0-9]+) = ({_NUMBER})", table):
        if name in prose:
            assert values[prose[name]] == float(value), (name, values[prose[name]], value)
            checked += 1
    assert checked >= 52, checked


def test_cessna_doc_agrees_with_its_file() -> None:
    """The geometry, mass, engine and derivative tables of docs/seed-notes.md section 3.1 equal the shipped file."""
    text = (ROOT / "docs" / "seed-notes.md").read_text(encoding="utf-8")
    section = text[text.index("### 3.1 ") : text.index("### 3.2 ")]
    values = _toml_values("cessna172")
    checked = 0
    columns: list[str] = []
    for row in section.splitlines():
        cells = [c.strip() for c in row.strip().strip("|").split("|")]
        if cells and cells[0] == "":
            columns = cells[1:]
            continue
        if cells and re.fullmatch(r"C_[LDmYln]", cells[0]):
            axis = cells[0][2]
            for col, cell in zip(columns, cells[1:], strict=True):
                if not cell:
                    continue
                suffix = {"0": "0", "alpha-dot": "_alphadot"}.get(col, f"_{col}")
                if col == "alpha / beta":
                    suffix = "_alpha" if axis in "LDm" else "_beta"
                key = f"C{axis}{suffix}"
                assert values[key] == float(cell), (key, values[key], cell)
                checked += 1
    scalars = {
        "wing area S": "S", "span b": "b", "mean chord c": "c", "mass m": "m", "CG_mac": "cg_mac", "g": "g",
        "I_xx": "Jx", "I_yy": "Jy", "I_zz": "Jz", "I_xz": "Jxz",
    }  # fmt: skip
    for label, key in scalars.items():
        m = re.search(rf"\| {re.escape(label)} \| ({_NUMBER})", section)
        assert m, label
        assert values[key] == float(m.group(1)), (label, values[key], m.group(1))
        checked += 1
    engine = ("v_ref", "rho_ref", "n_v", "n_rho", "X_F", "Z_F", "T_max")
    for name in engine:
        m = re.search(rf"`{name} = ({_NUMBER})", section)
        assert m, name
        assert values[name] == float(m.group(1)), (name, values[name], m.group(1))
        checked += 1
    m = re.search(rf"\| y_CG, z_CG \| ({_NUMBER}), ({_NUMBER}) m \|", section)
    assert m and (values["y_cg"], values["z_cg"]) == (float(m.group(1)), float(m.group(2)))
    assert values["alpha_F"] == pytest.approx(math.radians(1.0), rel=1e-15)
    assert checked >= 45, checked
