"""docs/algorithms.md against the code: its sections, its citations and its parameter tables.

The code, the docs and the report cite the algorithm reference as ``algorithms.md §N``; these
tests hold every such citation to a section that exists, every link into the page to a heading
that exists, every built-in controller's parameters to a row of a parameter table with the
current default, and the repository to citing no internal document (the project's reading of
the thesis does not ship, so a citation of it would point at nothing).
"""

from __future__ import annotations

import ast
import dataclasses
import io
import math
import re
import tokenize
from decimal import Decimal
from pathlib import Path

import pytest

from epuck_swarm import catalogue, config, faults, registry

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "docs" / "algorithms.md"
#: Folders and files searched for citations (the repository minus environments and outputs).
SEARCHED = (
    "epuck_swarm",
    "controllers",
    "worlds",
    "analysis",
    "docs",
    "designs",
    "tests",
    "examples",
    ".ci",
    "README.md",
    "CHANGELOG.md",
    "pyproject.toml",
)
TEXT_SUFFIXES = {".py", ".md", ".toml", ".sh", ".txt", ".cfg", ".yml", ".yaml", ""}
SKIPPED_PARTS = {"__pycache__", ".venv", "build", "dist", "node_modules"}

#: ``algorithms.md §4.3``, ``algorithms.md §4.3, 10``, ``algorithms.md §7 and §10``.
CITATION = re.compile(r"algorithms\.md\s*§\s*\d+(?:\.\d+)*(?:\s*(?:,|and)\s*§?\s*\d+(?:\.\d+)*)*")
SECTION_NUMBER = re.compile(r"\d+(?:\.\d+)*")
#: A link into the reference: ``algorithms.md#42-desert-ant``.
LINK = re.compile(r"algorithms\.md#([\w\-]+)")
#: The internal document cited by name, in prose: the word in capitals (not the ``SPEC``
#: attribute a controller module defines: ``SPEC = ...``, ``module.SPEC``, an entry point's
#: ``module:SPEC``), or "spec" with
#: a section number.
INTERNAL = re.compile(r"(?<![.:\w])SPEC(?!\w|\.\w|\s*=)|(?i:\bspec\s*(?:§|\d))")
CODE_SPAN = re.compile(r"``.*?``|`[^`\n]*`")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
#: A Python string that is one identifier (``match="SPEC"``) names a thing, not a document.
IDENTIFIER_STRING = re.compile(r"^[rbuRBU]*([\"']{1,3})\w+\1$")


def searched_files() -> list[Path]:
    """Every text file of the repository that is not this test."""
    out = []
    for name in SEARCHED:
        top = ROOT / name
        paths = [top] if top.is_file() else sorted(top.rglob("*")) if top.is_dir() else []
        for path in paths:
            rel = path.relative_to(ROOT)
            if (
                path.is_file()
                and path.suffix in TEXT_SUFFIXES
                and not SKIPPED_PARTS.intersection(rel.parts)
                and not any(p.endswith(".egg-info") for p in rel.parts)
                and path != Path(__file__).resolve()
            ):
                out.append(path)
    return out


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces as hyphens."""
    text = re.sub(r"[`*_]", "", heading.strip().lower())
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def headings() -> list[str]:
    text = FENCE.sub("", REFERENCE.read_text(encoding="utf-8"))
    return [m.group(1) for m in re.finditer(r"^#{1,6} (.+)$", text, re.M)]


def sections() -> set[str]:
    """The numbered sections of the reference: ``## 4 ...`` and ``### 4.2 ...``."""
    found = set()
    for h in headings():
        m = re.match(r"(\d+(?:\.\d+)*) ", h)
        if m:
            found.add(m.group(1))
    return found


def anchors() -> set[str]:
    return {slug(h) for h in headings()}


def cited_sections(text: str) -> list[str]:
    """Every section number in the ``algorithms.md §N`` citations of ``text``."""
    out = []
    for m in CITATION.finditer(text):
        out += SECTION_NUMBER.findall(m.group(0).split("§", 1)[1])
    return out


def test_the_reference_has_the_numbered_sections_the_code_was_written_against():
    numbered = sections()
    assert {str(n) for n in range(1, 11)} <= numbered
    assert {"4.1", "4.2", "4.3", "4.4", "4.5", "4.6"} <= numbered


def test_every_citation_names_a_section_that_exists():
    numbered = sections()
    missing = []
    for path in searched_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        for number in cited_sections(text):
            if number not in numbered:
                missing.append(f"{path.relative_to(ROOT)}: algorithms.md §{number}")
    assert not missing, "citations of sections docs/algorithms.md does not have:\n" + "\n".join(
        missing
    )


def test_the_reference_cites_its_own_sections_only():
    text = REFERENCE.read_text(encoding="utf-8")
    numbered = sections()
    bad = [n for n in re.findall(r"(?<!thesis )§\s*(\d+(?:\.\d+)*)", text) if n not in numbered]
    assert not bad


def test_every_link_into_the_reference_finds_its_heading():
    known = anchors()
    broken = []
    for path in searched_files():
        text = path.read_text(encoding="utf-8", errors="replace")
        links = LINK.findall(text)
        if path == REFERENCE:
            links += re.findall(r"\]\(#([\w\-]+)\)", text)
        broken += [f"{path.relative_to(ROOT)}: #{a}" for a in links if a not in known]
    assert not broken, "links to headings docs/algorithms.md does not have:\n" + "\n".join(broken)


def prose(path: Path) -> list[str]:
    """The parts of a file a reader reads as text: Python comments and strings, Markdown
    outside code, the rest whole; code spans removed."""
    text = path.read_text(encoding="utf-8", errors="replace")
    if path.suffix == ".py":
        parts = []
        for tok in tokenize.generate_tokens(io.StringIO(text).readline):
            if tok.type == tokenize.COMMENT or (
                tok.type == tokenize.STRING and not IDENTIFIER_STRING.match(tok.string)
            ):
                parts.append(tok.string)
            elif tok.type == getattr(tokenize, "FSTRING_MIDDLE", -1):
                parts.append(tok.string)
    elif path.suffix == ".md":
        parts = [FENCE.sub("", text)]
    else:
        parts = [text]
    return [CODE_SPAN.sub("", p) for p in parts]


def test_no_internal_document_is_cited():
    found = []
    for path in searched_files():
        for part in prose(path):
            for line in part.splitlines():
                if INTERNAL.search(line):
                    found.append(f"{path.relative_to(ROOT)}: {line.strip()}")
    assert not found, (
        "cite docs/algorithms.md (algorithms.md §N) or the thesis's own sections instead:\n"
        + "\n".join(found)
    )


def test_the_internal_citation_pattern_catches_the_forms_it_must():
    for text in ("SPEC 4.3", "SPEC §10", "the SPEC's ring", "follow the SPEC.", "spec 7"):
        assert INTERNAL.search(text), text
    for text in ("SPEC = ControllerSpec(", "module.SPEC", "SPEC.measures", "ControllerSpec"):
        assert not INTERNAL.search(text), text


# -- the parameter tables ------------------------------------------------------------------


def table_rows(text: str) -> list[list[str]]:
    """Rows (cells) of every Markdown table whose header starts ``| parameter | default |``."""
    rows, header = [], None
    for line in FENCE.sub("", text).splitlines():
        if not line.startswith("|"):
            header = None
            continue
        cells = [c.strip() for c in line.strip().strip("|").split("|")]
        if header is None:
            header = cells
            continue
        if set("".join(cells)) <= set("-: "):
            continue
        if [h.lower() for h in header[:2]] == ["parameter", "default"]:
            rows.append(cells)
    return rows


def parameter_rows() -> dict[str, str]:
    """``{name: default cell}`` of every parameter table, the name the first code span."""
    out: dict[str, str] = {}
    for cells in table_rows(REFERENCE.read_text(encoding="utf-8")):
        m = re.match(r"`([^`]+)`", cells[0])
        assert m, f"a parameter row without a `name`: {cells[0]}"
        assert m.group(1) not in out, f"{m.group(1)} is listed twice"
        out[m.group(1)] = cells[1]
    return out


def first_literal(cell: str) -> str:
    m = re.search(r"`([^`]+)`", cell)
    assert m, f"a default without a `value`: {cell}"
    return m.group(1)


_ALLOWED = (ast.Expression, ast.BinOp, ast.UnaryOp, ast.Constant, ast.Name, ast.Call, ast.Load)
_OPS = (ast.Add, ast.Sub, ast.Mult, ast.Div, ast.Pow, ast.USub)


def evaluate(literal: str) -> float:
    """A number written with pi and sqrt (``pi/3``, ``2*pi``), evaluated without eval."""
    tree = ast.parse(literal.replace("π", "pi"), mode="eval")
    for node in ast.walk(tree):
        if isinstance(node, ast.Name):
            assert node.id in ("pi", "sqrt"), literal
        elif not isinstance(node, _ALLOWED + _OPS):
            raise AssertionError(f"not a number: {literal}")
    names = {"__builtins__": {}, "pi": math.pi, "sqrt": math.sqrt}
    return float(eval(compile(tree, "<default>", "eval"), names))


def same(literal: str, value: object) -> bool:
    """Whether a written default is ``value``: numbers to the precision written."""
    if isinstance(value, bool):
        return literal == ("true" if value else "false")
    if isinstance(value, str):
        return literal == value
    if isinstance(value, int | float):
        if re.fullmatch(r"[-+]?\d+(\.\d*)?([eE][-+]?\d+)?", literal):
            written = Decimal(literal)
            step = Decimal(1).scaleb(written.as_tuple().exponent)
            return Decimal(repr(float(value))).quantize(step) == written
        return math.isclose(evaluate(literal), float(value), rel_tol=1e-12)
    return literal == str(value)


def test_same_compares_numbers_to_the_precision_written():
    assert same("10", 10.0) and same("1.207", (1 + math.sqrt(2)) / 2) and same("3.7e-5", 3.7e-5)
    assert same("pi/3", math.pi / 3) and same("true", True) and same("front", "front")
    assert not same("1.208", (1 + math.sqrt(2)) / 2) and not same("pi/2", math.pi / 3)
    assert not same("0.8", 0.9) and not same("false", True) and not same("15", 16)


def default_of(f: dataclasses.Field) -> object:
    if f.default is not dataclasses.MISSING:
        return f.default
    assert f.default_factory is not dataclasses.MISSING
    return f.default_factory()


def builtin_specs() -> list[registry.ControllerSpec]:
    return [registry.get(name) for name in catalogue.CONTROLLERS]


def owner(cls: type, name: str) -> type:
    """The class in ``cls``'s hierarchy that declares field ``name`` (and its default)."""
    for klass in cls.__mro__:
        if name in vars(klass).get("__annotations__", {}):
            return klass
    raise AssertionError(f"{cls.__name__}.{name} is declared nowhere")


def test_every_builtin_controller_parameter_is_listed_with_its_default():
    """A field is listed under ``section.field`` (its own controller's, or the controller
    whose class declares it: the threshold forager's ``desert_ant.t_load``), or bare when a
    shared class without a section declares it (the random walk's ``walk_max_length``)."""
    rows = parameter_rows()
    specs = builtin_specs()
    section_of = {s.params_type: s.name for s in specs}
    problems = []
    for spec in specs:
        for f in dataclasses.fields(spec.params_type):
            declared = owner(spec.params_type, f.name)
            keys = [f"{spec.name}.{f.name}"]
            keys.append(f"{section_of[declared]}.{f.name}" if declared in section_of else f.name)
            key = next((k for k in keys if k in rows), None)
            if key is None:
                problems.append(f"{spec.name}.{f.name}: not in a parameter table (as {keys})")
                continue
            value = default_of(f)
            if not same(first_literal(rows[key]), value):
                problems.append(f"{key}: listed as {rows[key]!r}, the default is {value!r}")
            for backend, values in spec.backend_defaults.items():
                if f.name in values:
                    spans = re.findall(r"`([^`]+)`", rows[key])
                    if backend not in rows[key] or not any(
                        same(s, values[f.name]) for s in spans[1:]
                    ):
                        problems.append(
                            f"{key}: the {backend} default {values[f.name]!r} is not stated"
                        )
    assert not problems, "docs/algorithms.md is out of date:\n" + "\n".join(problems)


def test_every_listed_parameter_exists_with_that_default():
    """Rows of engine and fault sections are checked against their dataclasses too."""
    specs = {s.name: s.params_type for s in builtin_specs()}
    engine = config.Engine()
    shared = {
        f.name
        for cls in specs.values()
        for f in dataclasses.fields(cls)
        if owner(cls, f.name) not in specs.values()
    }
    problems = []
    for key, cell in parameter_rows().items():
        section, _, name = key.rpartition(".")
        if not section:
            if name not in shared:
                problems.append(f"{key}: not a shared controller parameter")
            continue
        if section in specs:
            cls = specs[section]
        elif section in config.ENGINE_SECTIONS:
            cls = type(getattr(engine, section))
        elif section == faults.SECTION:
            cls = faults.Faults
        else:
            problems.append(f"{key}: no such parameter section")
            continue
        fields = {f.name: f for f in dataclasses.fields(cls)}
        if name not in fields:
            problems.append(f"{key}: {cls.__name__} has no such field")
        elif not same(first_literal(cell), default_of(fields[name])):
            problems.append(
                f"{key}: listed as {cell!r}, the default is {default_of(fields[name])!r}"
            )
    assert not problems, (
        "docs/algorithms.md lists parameters the code does not have:\n" + "\n".join(problems)
    )


@pytest.mark.parametrize("name", sorted(catalogue.CONTROLLERS))
def test_every_state_of_a_builtin_controller_is_described(name):
    text = REFERENCE.read_text(encoding="utf-8")
    spans = set(re.findall(r"`([^`]+)`", text))
    spec = registry.get(name)
    assert set(spec.states) <= spans, f"{name}: states not described: {set(spec.states) - spans}"
    assert set(spec.roles) - {"forager"} <= spans, f"{name}: roles not described"
