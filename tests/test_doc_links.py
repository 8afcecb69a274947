"""The documentation holds together: every relative link in README.md and docs/ (pages and
their #anchors) resolves, README stays a short door (at most 1,500 words) and every docs page is
reachable from README or another docs page. That docs/PARAMETERS.md is current is checked in
tests/test_plan.py (test_the_parameter_reference_in_docs_is_current)."""

from __future__ import annotations

import glob
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
README = os.path.join(ROOT, "README.md")
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
DOCS = sorted(glob.glob(os.path.join(ROOT, "docs", "**", "*.md"), recursive=True))
PAGES = [README] + DOCS
README_MAX_WORDS = 1500


def relative_links(text: str, keep_anchor: bool = False) -> list[str]:
    """The link targets of ``text`` that point into the repository (no scheme, no bare
    anchor), without their #anchor unless ``keep_anchor``."""
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        out.append(target if keep_anchor else target.split("#", 1)[0])
    return out


def anchors(text: str) -> set[str]:
    """The GitHub anchors of the Markdown headings of ``text``: lower case, punctuation other
    than ``-`` and ``_`` dropped, spaces as ``-`` (headings inside code fences are not
    headings)."""
    out = set()
    fenced = False
    for line in text.splitlines():
        if line.startswith("```"):
            fenced = not fenced
        m = re.match(r"^#{1,6}\s+(.*?)\s*#*\s*$", line)
        if m and not fenced:
            out.add(re.sub(r"[^\w\- ]", "", m.group(1).lower()).replace(" ", "-"))
    return out


def read(path: str) -> str:
    with open(path, encoding="utf-8") as fh:
        return fh.read()


def test_the_link_pattern_finds_relative_links_only():
    text = ("see [a](docs/A.md), [b](docs/B.md#part), [c](https://x.org/y.md), [d](#here), "
            "[e](mailto:x@y.z) and [f](../shared/README.md \"title\")")
    assert relative_links(text) == ["docs/A.md", "docs/B.md", "../shared/README.md"]
    assert relative_links(text, keep_anchor=True)[1] == "docs/B.md#part"


def test_anchors_follow_githubs_rule():
    text = ("# Batch builds: make targets\n## Checking a scene's yarns\n"
            "### yarn-relax: error against run time\n```sh\n# not a heading\n```\n")
    assert anchors(text) == {"batch-builds-make-targets", "checking-a-scenes-yarns",
                             "yarn-relax-error-against-run-time"}


@pytest.mark.parametrize("page", PAGES, ids=lambda p: os.path.relpath(p, ROOT))
def test_every_relative_link_resolves(page):
    here = os.path.dirname(page)
    missing = [t for t in relative_links(read(page))
               if not t.startswith("../shared/") and not os.path.exists(os.path.join(here, t))]
    assert missing == [], f"{os.path.relpath(page, ROOT)} links to missing {missing}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: os.path.relpath(p, ROOT))
def test_every_anchor_names_a_heading(page):
    text = read(page)
    here = os.path.dirname(page)
    targets = [(page, t[1:]) for t in LINK.findall(text) if t.startswith("#")]
    for t in relative_links(text, keep_anchor=True):
        path, _, anchor = t.partition("#")
        if anchor and path.endswith(".md") and not path.startswith("../shared/"):
            targets.append((os.path.normpath(os.path.join(here, path)), anchor))
    broken = [f"{os.path.relpath(p, ROOT)}#{a}" for p, a in targets
              if os.path.exists(p) and a not in anchors(read(p))]
    assert broken == [], f"{os.path.relpath(page, ROOT)} links to missing headings {broken}"


def test_readme_is_at_most_1500_words():
    words = len(read(README).split())
    assert words <= README_MAX_WORDS, (
        f"README.md has {words} words (at most {README_MAX_WORDS}): move detail into docs/")


def test_every_docs_page_is_linked_from_readme_or_another_docs_page():
    linked = set()
    for page in PAGES:
        here = os.path.dirname(page)
        linked |= {os.path.normpath(os.path.join(here, t)) for t in relative_links(read(page))
                   if os.path.normpath(os.path.join(here, t)) != os.path.normpath(page)}
    orphans = [os.path.relpath(p, ROOT) for p in DOCS if os.path.normpath(p) not in linked]
    assert orphans == [], f"docs pages no page links to: {orphans}"
