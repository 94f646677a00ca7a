"""Every relative link and anchor in README.md and docs/**/*.md leads somewhere.

A link ``[text](target)`` or image ``![alt](target)`` whose target is not a URL must name
a file or folder that exists (relative to the page), and its ``#anchor``, if any, must be
a heading of the target page under GitHub's rules for heading anchors: the heading's
text lower-cased, its markup (code spans, emphasis, links) reduced to the text, every
character that is not a letter, digit, space, hyphen or underscore dropped, spaces
turned into hyphens; a repeated heading gets ``-1``, ``-2``, ... Text inside fenced code
blocks and code spans is neither a link nor a heading.
"""
from __future__ import annotations

import re
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]

FENCE = re.compile(r"^\s*(```|~~~)")
HEADING = re.compile(r"^(#{1,6})\s+(.*?)\s*#*\s*$")
CODE_SPAN = re.compile(r"(`+)(.+?)\1")
#: [text](target) and ![alt](target), target without spaces, optional "title"
LINK = re.compile(r"!?\[(?:[^\]\[]|\[[^\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
HTML_ANCHOR = re.compile(r"<a\s+(?:name|id)=\"([^\"]+)\"", re.IGNORECASE)
URL = re.compile(r"^[a-z][a-z0-9+.-]*:", re.IGNORECASE)


def pages(root: Path = REPO) -> list[Path]:
    """README.md and every Markdown page under docs/."""
    return [root / "README.md", *sorted((root / "docs").rglob("*.md"))]


def prose_lines(text: str) -> list[tuple[int, str]]:
    """(line number, line) outside fenced code blocks."""
    out, fenced = [], False
    for number, line in enumerate(text.splitlines(), 1):
        if FENCE.match(line):
            fenced = not fenced
            continue
        if not fenced:
            out.append((number, line))
    return out


def slug(heading: str) -> str:
    """GitHub's anchor for a heading's text (before de-duplication)."""
    parts = []
    for i, piece in enumerate(CODE_SPAN.split(heading)):
        # CODE_SPAN.split gives text, fence, code, text, fence, code, ...
        if i % 3 == 1:
            continue
        if i % 3 == 0:  # prose: a link's text only, no HTML tags, no emphasis markers
            piece = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", piece)
            piece = re.sub(r"<[^>]+>", "", piece)
            piece = re.sub(r"(?<!\w)_+|_+(?!\w)", "", piece.replace("*", ""))
        parts.append(piece)
    return re.sub(r"[^\w\- ]", "", "".join(parts).strip().lower()).replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every anchor a page offers: its headings' slugs (repeats numbered) and HTML anchors."""
    seen: dict[str, int] = {}
    out: set[str] = set()
    for _, line in prose_lines(text):
        out.update(HTML_ANCHOR.findall(line))
        match = HEADING.match(line)
        if not match:
            continue
        base = slug(match.group(2))
        count = seen.get(base, 0)
        seen[base] = count + 1
        out.add(base if count == 0 else f"{base}-{count}")
    return out


def links(text: str) -> list[tuple[int, str]]:
    """(line number, target) of every link and image outside code."""
    out = []
    for number, line in prose_lines(text):
        for match in LINK.finditer(CODE_SPAN.sub("", line)):
            out.append((number, match.group(1)))
    return out


def dead_links(page: Path, root: Path = REPO) -> list[str]:
    """Each relative link of ``page`` whose file or anchor is missing, as 'page:line: why'."""
    problems = []
    text = page.read_text(encoding="utf-8")
    for number, target in links(text):
        if URL.match(target):
            continue
        path_part, _, anchor = target.partition("#")
        where = f"{page.relative_to(root)}:{number}: {target}"
        destination = (page.parent / path_part).resolve() if path_part else page
        if not destination.exists():
            problems.append(f"{where}: no such file")
            continue
        if anchor and destination.suffix == ".md" and anchor not in anchors(destination.read_text(encoding="utf-8")):
            problems.append(f"{where}: no heading #{anchor} in {destination.relative_to(root.resolve())}")
        elif anchor and destination.suffix != ".md":
            problems.append(f"{where}: an anchor into a file that is not a Markdown page")
    return problems


@pytest.mark.parametrize("page", pages(), ids=lambda p: str(p.relative_to(REPO)))
def test_every_relative_link_and_anchor_resolves(page):
    assert page.exists(), page
    problems = dead_links(page)
    assert not problems, "\n".join(problems)


def test_every_docs_page_is_reachable_from_the_readme():
    """A reader finds each page: every docs/ page is linked from the README or from a
    page the README links to, transitively."""
    reached, todo = set(), [REPO / "README.md"]
    while todo:
        page = todo.pop()
        if page in reached:
            continue
        reached.add(page)
        for _, target in links(page.read_text(encoding="utf-8")):
            path_part = target.partition("#")[0]
            if path_part and not URL.match(target) and path_part.endswith(".md"):
                destination = (page.parent / path_part).resolve()
                if destination.exists():
                    todo.append(destination)
    unreached = [str(p.relative_to(REPO)) for p in pages() if p.resolve() not in {r.resolve() for r in reached}]
    assert not unreached, unreached


@pytest.mark.parametrize("heading, expected", [
    ("The scenario format", "the-scenario-format"),
    ("Results, failures, resume", "results-failures-resume"),
    ("Physics placement (paper sections 1 and 2)", "physics-placement-paper-sections-1-and-2"),
    ("`step_multiple` and FMI 3.0", "step_multiple-and-fmi-30"),
    ("**Bold** and [a link](x.md)", "bold-and-a-link"),
    ("_emphasis_ on `_start` values", "emphasis-on-_start-values"),
    ("A -- B", "a----b"),
])
def test_slug_follows_githubs_rules(heading, expected):
    assert slug(heading) == expected


def test_a_dead_link_and_a_dead_anchor_are_found(tmp_path):
    """The checker can fail: a page linking a missing file, a missing heading of another
    page and a missing heading of its own is reported three times; links that resolve,
    URLs, a repeated heading's numbered anchor and links inside code are not."""
    (tmp_path / "docs").mkdir()
    (tmp_path / "docs" / "other.md").write_text("# Other\n\n## Part\n\n## Part\n")
    (tmp_path / "README.md").write_text(
        "# Top\n\n## Here it is\n\n"
        "[ok](docs/other.md) [ok](docs/other.md#part) [ok](docs/other.md#part-1) [ok](#here-it-is)\n"
        "[web](https://example.org/missing.md#nowhere) `[code](missing-in-code.md)`\n"
        "```\n[fenced](missing-in-fence.md)\n```\n"
        "[dead file](docs/missing.md)\n"
        "[dead anchor](docs/other.md#part-2)\n"
        "![dead own anchor](#not-here)\n")
    problems = dead_links(tmp_path / "README.md", tmp_path)
    assert len(problems) == 3, problems
    assert problems[0].startswith("README.md:10: docs/missing.md: no such file")
    assert problems[1].startswith("README.md:11: docs/other.md#part-2: no heading #part-2")
    assert problems[2].startswith("README.md:12: #not-here: no heading #not-here")
