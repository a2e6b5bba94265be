"""Every relative link and image of README.md and docs/*.md resolves: the file exists, and
an anchor ``#...`` names a heading of that file (GitHub's heading slugs). Fast: text only."""
import re
import unicodedata
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]

FENCE = re.compile(r"^(```|~~~).*?^\1[^\n]*$", re.M | re.S)
INDENTED = re.compile(r"(?:^(?: {4}|\t)[^\n]*\n)+", re.M)   # indented code blocks
INLINE_CODE = re.compile(r"(`+)(?:(?!\1).)+?\1", re.S)
#: [text](target) and ![alt](target), target without spaces, optional "title"
LINK = re.compile(r"!?\[(?:[^\[\]]|\[[^\[\]]*\])*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
REFERENCE = re.compile(r"^ {0,3}\[[^\]]+\]:\s*<?(\S+?)>?(?:\s+.*)?$", re.M)
HEADING = re.compile(r"^ {0,3}(#{1,6})[ \t]+(.+?)[ \t#]*$", re.M)


def strip_code(text: str) -> str:
    """The text without fenced, indented and inline code (links there are not links)."""
    text = FENCE.sub("", text)
    text = INDENTED.sub("", text)
    return INLINE_CODE.sub("", text)


def slug(heading: str) -> str:
    """GitHub's anchor of a heading: markup dropped, lower case, punctuation removed except
    '-' and '_', spaces to '-'."""
    text = re.sub(r"!?\[([^\]]*)\]\([^)]*\)", r"\1", heading)     # a link keeps its text
    text = text.replace("`", "").strip().lower()
    text = "".join(c for c in text if c in " -_" or unicodedata.category(c)[0] in "LN")
    return text.replace(" ", "-")


def anchors(text: str) -> set[str]:
    """Every heading anchor of a page (a repeated heading gets -1, -2, ...)."""
    seen: dict[str, int] = {}
    out = set()
    for _, title in HEADING.findall(FENCE.sub("", text)):
        s = slug(title)
        n = seen.get(s, 0)
        out.add(s if n == 0 else f"{s}-{n}")
        seen[s] = n + 1
    return out


def links(text: str) -> list[str]:
    body = strip_code(text)
    return LINK.findall(body) + REFERENCE.findall(body)


def broken_links(page: Path, text: str | None = None) -> list[str]:
    """What does not resolve in one page: '<target>: <why>' for each bad relative link."""
    text = page.read_text() if text is None else text
    bad = []
    for target in links(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target, re.I) or target.startswith("//"):
            continue    # http:, https:, mailto: ... are not checked here
        path_part, _, anchor = target.partition("#")
        file = (page.parent / path_part).resolve() if path_part else page
        if not file.exists():
            bad.append(f"{target}: no file {file}")
            continue
        if anchor and file.is_file() and file.suffix == ".md" and anchor not in anchors(file.read_text()):
            bad.append(f"{target}: no heading '#{anchor}' in {file.name}")
    return bad


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_and_image_resolves(page):
    assert broken_links(page) == []


def test_the_checker_finds_a_broken_file_anchor_and_image(tmp_path):
    (tmp_path / "other.md").write_text("# Other page\n\n## A `code` heading: with (punctuation)\n")
    (tmp_path / "fig.png").write_bytes(b"")
    page = tmp_path / "page.md"
    text = ("# Title\n\n## Title\n\nGood: [o](other.md#a-code-heading-with-punctuation), [self](#title-1),"
            " ![f](fig.png), [web](https://example.org/x).\n"
            "Bad: [gone](missing.md), [anchor](other.md#nowhere), ![img](no.png), [self](#title-2).\n\n"
            "    [not a link in an indented block](missing2.md)\n\n"
            "`[nor in code](missing3.md)`\n\n```\n[nor in a fence](missing4.md)\n```\n")
    page.write_text(text)
    bad = broken_links(page)
    assert [b.split(":")[0] for b in bad] == ["missing.md", "other.md#nowhere", "no.png", "#title-2"]


def test_slugs_follow_github():
    assert slug("The native line FMU (no Python in the host)") == "the-native-line-fmu-no-python-in-the-host"
    assert slug("8.2 Not in the paper: `D`, `e_r`, `R_c` and the nine coefficients (a calibration)") == \
        "82-not-in-the-paper-d-e_r-r_c-and-the-nine-coefficients-a-calibration"
    assert slug("fmpy's `simulate_ssp` (tested)") == "fmpys-simulate_ssp-tested"
