"""The documentation holds together: every pointer into docs/model.md lands on a heading, and
the model is referred to by that page, not by an internal spec."""

import re
from pathlib import Path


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


def model_headings() -> list[tuple[int, str]]:
    """(level, text) of every heading of docs/model.md outside code blocks."""
    headings, fenced = [], False
    for line in MODEL.read_text(encoding="utf-8").splitlines():
        if line.startswith("```"):
            fenced = not fenced
        elif not fenced and (m := re.match(r"(#{1,6}) (.+?)\s*#*\s*$", line)):
            headings.append((len(m.group(1)), m.group(2)))
    return headings


def model_anchors() -> set[str]:
    """Every anchor of docs/model.md, with GitHub's -1, -2 suffixes for repeated headings."""
    anchors, seen = set(), {}
    for _, text in model_headings():
        anchor = github_anchor(text)
        count = seen.get(anchor, 0)
        seen[anchor] = count + 1
        anchors.add(anchor if count == 0 else f"{anchor}-{count}")
    return anchors


def sources() -> list[Path]:
    """The files that may point into docs/model.md: README, docs, the package's source."""
    return [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md")), *sorted((ROOT / "src").rglob("*.py"))]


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
