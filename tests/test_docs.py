"""The documentation a newcomer reads: every relative link and cited file resolves, the README stays
short and starts with the two set-up commands, and nothing cites a file outside the repository.

Links are checked as GitHub renders them: a relative path from the page's folder, optionally with a
``#fragment`` that must be the slug of a heading of the target page.
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = sorted([ROOT / "README.md", ROOT / "CHANGELOG.md", *(ROOT / "docs").glob("*.md")])
LINK = re.compile(r"!?\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
FENCE = re.compile(r"^(```|~~~).*?^\1", re.S | re.M)
CODE_SPAN = re.compile(r"`([^`\n]+)`")
#: a code span naming a file of the repository by its path from the root
REPO_PATH = re.compile(r"(?:docs|bench|tests|examples|tools|src)/[\w./-]+\.\w+")
README_LINES = 250


def _prose(text: str) -> str:
    """The page without its fenced code blocks (code may hold brackets that are not links)."""
    return FENCE.sub("", text)


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def _anchors(page: Path) -> set[str]:
    seen: dict[str, int] = {}
    out = set()
    for line in _prose(page.read_text(encoding="utf-8")).splitlines():
        if match := re.match(r"#{1,6}\s+(.*)", line):
            slug = _slug(match.group(1))
            n = seen.get(slug, 0)
            seen[slug] = n + 1
            out.add(slug if n == 0 else f"{slug}-{n}")
    return out


def _links(page: Path) -> list[str]:
    return [t for t in LINK.findall(_prose(page.read_text(encoding="utf-8")))
            if not re.match(r"[a-z]+:", t)]  # http:, https:, mailto: are not checked here


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page):
    broken = []
    for target in _links(page):
        path, _, fragment = target.partition("#")
        dest = (page.parent / path).resolve() if path else page
        if not dest.exists():
            broken.append(f"{target} (no file {dest.relative_to(ROOT) if dest.is_relative_to(ROOT) else dest})")
        elif fragment and dest.suffix == ".md" and fragment not in _anchors(dest):
            broken.append(f"{target} (no heading #{fragment} in {dest.name})")
    assert not broken, f"{page.name}: broken links: {'; '.join(broken)}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_cited_repository_file_exists(page):
    missing = [span for span in CODE_SPAN.findall(_prose(page.read_text(encoding="utf-8")))
               if REPO_PATH.fullmatch(span) and not (ROOT / span).exists()]
    assert not missing, f"{page.name} cites files that are not in the repository: {', '.join(missing)}"


def test_the_readme_is_short_and_starts_with_the_two_commands():
    lines = (ROOT / "README.md").read_text(encoding="utf-8").splitlines()
    assert len(lines) <= README_LINES, f"README.md has {len(lines)} lines, at most {README_LINES}"
    commands = [line.split("#")[0].strip() for line in lines[:4]]
    assert commands == ["```bash", "make demo", "make test", "```"], lines[:4]


def test_no_citation_of_a_design_file_outside_the_repository():
    cited = [str(p.relative_to(ROOT)) for p in [*PAGES, *(ROOT / "src").rglob("*.py")]
             if "DESIGN.md" in p.read_text(encoding="utf-8")]
    assert not cited, f"cite docs/conventions.md or docs/architecture.md instead of DESIGN.md: {', '.join(cited)}"


def test_the_slug_rule_on_known_headings():
    assert _slug("The JSON contract") == "the-json-contract"
    assert _slug("One state, from the command line to the kernels") == "one-state-from-the-command-line-to-the-kernels"
    assert _slug("Physics speed: one assessment, its levers, batches") == "physics-speed-one-assessment-its-levers-batches"
    assert _slug("Quasi-static stabiliser (`method=\"quasistatic\"`)") == "quasi-static-stabiliser-methodquasistatic"


# --- docs/architecture.md against the code: the layer diagram is the rule the imports follow ---

ARCHITECTURE = ROOT / "docs" / "architecture.md"
PACKAGE = ROOT / "src" / "tracktrav"
#: imports against the layer order that docs/architecture.md lists under "Where the code departs from
#: the layer plan" (importer file, imported layer); a new one is a change of the architecture.
KNOWN_DEPARTURES: set = set()


def _layer_order() -> dict[str, int]:
    """Layer name -> its place in the diagram of docs/architecture.md (same place: same layer)."""
    line = next(line for line in ARCHITECTURE.read_text(encoding="utf-8").splitlines()
                if line.startswith("ground floor ->"))
    return {name.strip(): rank for rank, group in enumerate(line.split("->")) for name in group.split("|")}


def _layer_of(parts: tuple[str, ...], order: dict[str, int]) -> str:
    """The layer of a module given its path parts below src/tracktrav (a file or a package)."""
    head = parts[0].removesuffix(".py")
    return head if head in order else "ground floor"


IMPORT_LINE = re.compile(r"^\s*(?:from\s+(\.+)([\w.]*)\s+import\s+\(?([\w, ]+)|from\s+tracktrav\.(\w+)|import\s+tracktrav\.(\w+))",
                         re.M)


def _imported_layers(path: Path) -> set[str]:
    """Top-level tracktrav names that ``path`` imports, at any depth (lazy imports included)."""
    rel = path.relative_to(PACKAGE).parts
    names = set()
    for dots, module, imported, absolute, plain in IMPORT_LINE.findall(path.read_text(encoding="utf-8")):
        if absolute or plain:
            names.add(absolute or plain)
            continue
        target = list(rel[:-1])[:len(rel) - len(dots)] + [m for m in module.split(".") if m]
        names.update([target[0]] if target else [n.strip() for n in imported.split(",") if n.strip()])
    return names


def test_every_package_of_src_is_a_layer_of_the_architecture_page():
    order = _layer_order()
    packages = {p.name for p in PACKAGE.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert packages <= set(order), (f"src/tracktrav/ has packages that docs/architecture.md's layer diagram "
                                    f"does not name: {', '.join(sorted(packages - set(order)))}")


def test_imports_point_down_the_layers_of_the_architecture_page():
    order = _layer_order()
    upward = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE)
        if rel.name in ("__init__.py", "__main__.py") and len(rel.parts) == 1:
            continue  # the package's front door re-exports every layer
        own = _layer_of(rel.parts, order)
        for name in _imported_layers(path):
            layer = _layer_of((name,), order)
            if layer != own and order[layer] > order[own] and (rel.as_posix(), layer) not in KNOWN_DEPARTURES:
                upward.append(f"{rel.as_posix()} ({own}) imports {name} ({layer})")
    assert not upward, "imports up the layers of docs/architecture.md: " + "; ".join(upward)


# --- every table of measured figures in docs/ names the command that printed it ---

#: a table holds measured figures when its header names a measure, or a cell holds a time, a size or a rate
MEASURED_HEADER = re.compile(r"\b(ms|us|seconds|median|measured|wall|CPU|RSS|p95|speed-up|converged|R²|MAE|time)\b",
                             re.I)
MEASURED_CELL = re.compile(r"\b\d[\d,.]*\s?(ms|us|µs|s|MB|MiB|GiB|states/s|x)(?=[\s|,;)]|$)")
#: a command of the repository: a bench script or the CLI
COMMAND = re.compile(r"bench/[\w./-]+\.py|\btracktrav [a-z]")
TABLE_RULE = re.compile(r"^\|[\s:|-]+\|$")


def _tables(text: str):
    """(line number, header, the text from the section's heading to the table, the table's rows) of a page."""
    lines = _prose(text).splitlines()
    for i, line in enumerate(lines):
        if (line.startswith("|") and (i == 0 or not lines[i - 1].startswith("|")) and i + 1 < len(lines)
                and TABLE_RULE.match(lines[i + 1])):
            head = max((j for j in range(i) if lines[j].startswith("#")), default=0)
            end = next((k for k in range(i, len(lines)) if not lines[k].startswith("|")), len(lines))
            yield i + 1, line, "\n".join(lines[head:i]), "\n".join(lines[i + 2:end])


def _generated_by_command(text: str) -> bool:
    """A page a script writes says so before its first section (every table on it is that script's)."""
    intro = text.split("\n## ", 1)[0]
    return "Generated by" in intro and bool(COMMAND.search(intro))


def test_the_table_rule_tells_measured_tables_and_their_commands():
    page = ("# P\n\n## A\n\n`python bench/x.py`:\n\n| run | wall s |\n|---|---|\n| a | 1.2 |\n\n"
            "## B\n\n| option | effect |\n|---|---|\n| --x | more |\n\n## C\n\n| scene | time |\n|---|---|\n| b | 3 s |\n")
    found = [(n, bool(MEASURED_HEADER.search(h) or MEASURED_CELL.search(rows)), bool(COMMAND.search(before)))
             for n, h, before, rows in _tables(page)]
    assert found == [(7, True, True), (13, False, False), (19, True, False)]


def test_every_table_of_measured_figures_names_its_command():
    missing = []
    for page in sorted((ROOT / "docs").glob("*.md")):
        text = page.read_text(encoding="utf-8")
        generated = _generated_by_command(text)
        for n, header, before, rows in _tables(text):
            measured = MEASURED_HEADER.search(header) or MEASURED_CELL.search(rows)
            if measured and not (generated or COMMAND.search(before)):
                missing.append(f"docs/{page.name}:{n} ({header[:60]})")
    assert not missing, ("tables of measured figures whose section names no `bench/...` or `tracktrav ...` command "
                         "before them: " + "; ".join(missing))


def test_the_terrain_model_reads_no_files():
    """`terrain/*.py` (the DEM, its surface, generators, features, clouds, meshes, reconstruction) is the
    model; file formats and ROS I/O are `terrain/io/`, reached only by `Terrain.load`/`save`."""
    import ast

    reaches = []
    for path in sorted((PACKAGE / "terrain").glob("*.py")):
        tree = ast.parse(path.read_text(encoding="utf-8"))
        allowed = {id(n) for f in ast.walk(tree) if isinstance(f, ast.FunctionDef) and f.name in ("load", "save")
                   and path.name == "dem.py" for n in ast.walk(f)}
        for node in ast.walk(tree):
            if isinstance(node, ast.ImportFrom) and id(node) not in allowed:
                module = ("." * node.level) + (node.module or "")
                if module in (".io", "..terrain.io", "tracktrav.terrain.io") or module.startswith((".io.", "tracktrav.terrain.io.")):
                    reaches.append(f"terrain/{path.name}:{node.lineno} imports {module}")
    assert not reaches, "the terrain model imports its file formats: " + "; ".join(reaches)
