"""The documentation holds together: every pointer into docs/model.md lands on a heading, and
the model is referred to by that page, not by an internal spec; every relative link lands on a
file (and heading); docs/cli.md is what the parsers make; every published table is what
docs/tables.py makes from its run's record, and every record names its run."""

import importlib.util
import json
import re
from pathlib import Path

import pytest


ROOT = Path(__file__).resolve().parents[1]
MODEL = ROOT / "docs" / "model.md"
LINK = re.compile(r"docs/model\.md#([A-Za-z0-9_\-]+)")
LOCAL_LINK = re.compile(r"\]\(#([A-Za-z0-9_\-]+)\)")


def github_anchor(heading: str) -> str:
    """GitHub's anchor of a heading: the rendered text lowercased, punctuation other than '-'
    and '_' dropped, spaces turned into '-'."""
    text = re.sub(r"\\(.)", r"\1", heading)          # markdown escapes: D\* -> D*
    text = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", text)  # links keep their text
    text = text.replace("`", "").strip().lower()
    text = re.sub(r"[^\w\- ]", "", text)
    return text.replace(" ", "-")


def page_headings(path: Path) -> list[tuple[int, str]]:
    """(level, text) of every heading of a Markdown page outside code blocks."""
    headings, fenced = [], False
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (m := re.match(r"(#{1,6}) (.+?)\s*#*\s*$", line)):
            headings.append((len(m.group(1)), m.group(2)))
    return headings


def model_headings() -> list[tuple[int, str]]:
    """(level, text) of every heading of docs/model.md outside code blocks."""
    return page_headings(MODEL)


def anchors(path: Path) -> set[str]:
    """Every anchor of a Markdown page, with GitHub's -1, -2 suffixes for repeated headings."""
    found, seen = set(), {}
    for _, text in page_headings(path):
        anchor = github_anchor(text)
        count = seen.get(anchor, 0)
        seen[anchor] = count + 1
        found.add(anchor if count == 0 else f"{anchor}-{count}")
    return found


def model_anchors() -> set[str]:
    """Every anchor of docs/model.md."""
    return anchors(MODEL)


def pages() -> list[Path]:
    """The project's Markdown pages: README, CHANGELOG, docs."""
    return [ROOT / "README.md", ROOT / "CHANGELOG.md", *sorted((ROOT / "docs").glob("*.md"))]


def sources() -> list[Path]:
    """The files that may point into docs/model.md: the pages, the package's source."""
    return [*pages(), *sorted((ROOT / "src").rglob("*.py"))]


def docs_script(name: str):
    """A script of docs/ (not a package) as a module."""
    spec = importlib.util.spec_from_file_location(f"docs_{name}", ROOT / "docs" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_github_anchor_rule():
    assert github_anchor("Rules and the action mask") == "rules-and-the-action-mask"
    assert github_anchor(r"The D\* Lite baseline") == "the-d-lite-baseline"
    assert github_anchor("Maps, suites and generated cases") == "maps-suites-and-generated-cases"
    assert github_anchor("`o_g` and R(A, d)") == "o_g-and-ra-d"


def test_model_headings_are_unique_and_listed_at_the_top():
    sections = [github_anchor(text) for level, text in model_headings() if level == 2]
    assert len(sections) == len(set(sections)), "two sections with one anchor"
    top = MODEL.read_text(encoding="utf-8").split("\n## ", 1)[0]
    listed = set(re.findall(r"`#([A-Za-z0-9_\-]+)`", top))
    assert listed == set(sections), f"the list at the top and the sections differ: {listed ^ set(sections)}"


def test_every_link_into_the_model_resolves():
    anchors = model_anchors()
    broken = []
    for path in sources():
        text = path.read_text(encoding="utf-8")
        found = LINK.findall(text) + (LOCAL_LINK.findall(text) if path == MODEL else [])
        broken += [f"{path.relative_to(ROOT)}: #{a}" for a in found if a not in anchors]
    assert not broken, "links to no heading of docs/model.md:\n" + "\n".join(broken)


def test_no_reference_to_the_internal_spec():
    pattern = re.compile(r"\bSPEC\b")
    hits = []
    for path in [ROOT / "README.md", *sorted((ROOT / "src").rglob("*.py"))]:
        for number, line in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
            if pattern.search(line):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not hits, f"{len(hits)} references to SPEC instead of docs/model.md:\n" + "\n".join(hits[:20])


MARKDOWN_LINK = re.compile(r"\]\(([^)\s]+)\)|<img src=\"([^\"]+)\"")


def test_every_relative_link_lands_on_a_file_and_heading():
    broken = []
    for page in pages():
        text = re.sub(r"```.*?```", "", page.read_text(encoding="utf-8"), flags=re.S)
        for match in MARKDOWN_LINK.finditer(text):
            target = match.group(1) or match.group(2)
            if re.match(r"[a-z]+:", target):
                continue
            file, _, anchor = target.partition("#")
            path = (page.parent / file).resolve() if file else page
            if not path.exists():
                broken.append(f"{page.relative_to(ROOT)}: {target}: no such file")
            elif anchor and path.suffix == ".md" and anchor not in anchors(path):
                broken.append(f"{page.relative_to(ROOT)}: {target}: no such heading")
    assert not broken, "broken links:\n" + "\n".join(broken)


# --- the README is a front door ------------------------------------------------------------------

README = ROOT / "README.md"


def test_the_readme_is_short():
    assert len(README.read_text(encoding="utf-8").splitlines()) <= 250


def test_the_quick_start_holds_the_two_commands_ci_runs():
    # .ci/run runs the lines of the first fenced block after "## Quick start", exactly as written.
    text = README.read_text(encoding="utf-8").split("\n## Quick start\n", 1)[1]
    block = text.split("```\n", 2)[1]
    assert block.splitlines() == ['pip install "torch==2.13.0" -e . && mappohr demo',
                                  'pip install "torch==2.13.0" -e ".[test]" && pytest']


def test_the_readme_tours_every_command():
    make_cli = docs_script("make_cli")
    commands = {name for name, _, parser in make_cli.walk(make_cli.parser())
                if name != "mappohr" and not make_cli.subcommands(parser)}
    toured = set(re.findall(r"^\| \[`(mappohr [a-z -]+)`\]\(docs/cli\.md#", README.read_text(encoding="utf-8"),
                            re.M))
    assert toured == commands, f"the README's table of commands and the parsers differ: {toured ^ commands}"


# --- generated pages -------------------------------------------------------------------------------

def test_cli_md_is_what_the_parsers_make():
    make_cli = docs_script("make_cli")
    assert (ROOT / "docs" / "cli.md").read_text(encoding="utf-8") == make_cli.render(), \
        "docs/cli.md is out of date: run python docs/make_cli.py"


def records() -> list[Path]:
    return sorted((ROOT / "docs" / "records").glob("*.json"))


@pytest.mark.parametrize("path", records(), ids=lambda p: p.stem)
def test_a_record_names_its_run(path):
    record = json.loads(path.read_text(encoding="utf-8"))
    commands = record.get("command")
    assert isinstance(commands, list) and commands and all(isinstance(c, str) and c for c in commands)
    commit = record.get("commit")
    commits = [commit] if isinstance(commit, str) else list(commit.values()) if isinstance(commit, dict) else None
    assert commits and all(isinstance(c, str) and c for c in commits), "commit: one, or one per part of the run"
    assert re.match(r"\d{4}-\d{2}-\d{2}", record.get("date", "")), "date: ISO 8601"
    cores = record.get("machine", {}).get("cores")
    assert (isinstance(cores, int) and cores > 0) or cores == "not recorded"
    software = record.get("software")
    assert software == "not recorded" or (isinstance(software, dict) and software)
    assert "summary" in record or "summaries" in record or "data" in record, "the run's results"


def test_every_table_is_made_from_its_record():
    tables = docs_script("tables")
    used = set()
    for page in tables.PAGES:
        text = page.read_text(encoding="utf-8")
        blocks = tables.BLOCK.findall(text)
        assert blocks, f"{page.relative_to(ROOT)} has no generated table"
        for _, name, body, _ in blocks:
            assert name in tables.TABLES, f"{page.relative_to(ROOT)}: no table named {name}"
            assert body == tables.render(name, page), \
                f"{page.relative_to(ROOT)}: table {name} differs from its record: run python docs/tables.py"
            used.add(name)
        # No figure typed by hand: a table outside the markers (the README's commands) holds no number
        # (code spans and link targets aside).
        outside = re.sub(r"```.*?```", "", tables.BLOCK.sub("", text), flags=re.S)
        stray = [line for line in outside.splitlines() if line.startswith("|")
                 and re.search(r"\b\d", re.sub(r"`[^`]*`|\]\([^)]*\)", "", line))]
        assert not stray, f"{page.relative_to(ROOT)}: figures in a table outside the markers: {stray[0]}"
    assert used == set(tables.TABLES), f"tables made but published nowhere: {set(tables.TABLES) - used}"
    assert {record for record, _ in tables.TABLES.values()} <= {p.stem for p in records()}
