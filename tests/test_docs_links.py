"""The README and docs/ link only to files that exist and to headings that are there."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"\]\(([^)\s]+)\)")
HEADING = re.compile(r"^#+\s+(.*)$", re.M)


def anchor(heading: str) -> str:
    """A heading's anchor as GitHub makes it: lower case, punctuation dropped, spaces to '-'."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


def test_anchor_follows_github() -> None:
    assert anchor("The same drawing at `fast`'s 640 × 360 (`configs/x.yaml`)") == (
        "the-same-drawing-at-fasts-640--360-configsxyaml"
    )


@pytest.mark.parametrize("page", PAGES, ids=lambda p: str(p.relative_to(ROOT)))
def test_every_relative_link_resolves(page: Path) -> None:
    broken = []
    for url in LINK.findall(page.read_text()):
        if re.match(r"[a-z]+:", url):
            continue
        path, _, frag = url.partition("#")
        target = (page.parent / path).resolve() if path else page
        if not target.exists():
            broken.append(url)
        elif frag and target.suffix == ".md":
            if frag not in {anchor(h) for h in HEADING.findall(target.read_text())}:
                broken.append(url)
    assert not broken, broken


def test_the_readme_is_an_entry_point_not_a_manual() -> None:
    """The README stays within 12 kB; reference and dated results go to docs/."""
    assert (ROOT / "README.md").stat().st_size <= 12_000
