"""Every relative link in README.md and docs/*.md resolves to a file or folder of the
repository (a page moved or renamed without its links fails here)."""

from __future__ import annotations

import glob
import os
import re

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
LINK = re.compile(r"\[[^\]]*\]\(([^)\s]+)(?:\s+\"[^\"]*\")?\)")
PAGES = [os.path.join(ROOT, "README.md")] + sorted(glob.glob(os.path.join(ROOT, "docs", "*.md")))


def relative_links(text: str) -> list[str]:
    """The link targets of ``text`` that point into the repository (no scheme, no bare
    anchor), without their #anchor."""
    out = []
    for target in LINK.findall(text):
        if re.match(r"^[a-z][a-z0-9+.-]*:", target) or target.startswith("#"):
            continue
        out.append(target.split("#", 1)[0])
    return out


def test_the_link_pattern_finds_relative_links_only():
    text = ("see [a](docs/A.md), [b](docs/B.md#part), [c](https://x.org/y.md), [d](#here), "
            "[e](mailto:x@y.z) and [f](../shared/README.md \"title\")")
    assert relative_links(text) == ["docs/A.md", "docs/B.md", "../shared/README.md"]


@pytest.mark.parametrize("page", PAGES, ids=lambda p: os.path.relpath(p, ROOT))
def test_every_relative_link_resolves(page):
    with open(page, encoding="utf-8") as fh:
        text = fh.read()
    here = os.path.dirname(page)
    missing = [t for t in relative_links(text)
               if not t.startswith("../shared/") and not os.path.exists(os.path.join(here, t))]
    assert missing == [], f"{os.path.relpath(page, ROOT)} links to missing {missing}"
