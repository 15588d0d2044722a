"""The documentation pages under docs/ and the citations of them in the repository.

Code, data files, notebooks and tests cite background facts as "docs/<page>.md s<N>[.<M>]".
Oracle: the page's own numbered headings ("## 4. ..." or "### 4.1 ..."). A citation of a
missing page or section fails here, so a renumbered page cannot leave stale citations behind.
"""

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"
CITATION = re.compile(r"docs/([A-Za-z0-9_-]+\.md) s(\d+(?:\.\d+)*)")
HEADING = re.compile(r"^#{2,4} (\d+(?:\.\d+)*)\.? ", re.MULTILINE)
CITING_FILES = ("*.py", "*.toml", "*.ipynb", "*.md")
SKIP_DIRS = {".git", "__pycache__", "build", "dist", ".pytest_cache", ".ruff_cache"}

pytestmark = pytest.mark.skipif(not DOCS.is_dir(), reason="needs the source tree's docs/")


def _citing_files():
    for pattern in CITING_FILES:
        for path in ROOT.rglob(pattern):
            rel = path.relative_to(ROOT)
            if SKIP_DIRS.isdisjoint(rel.parts) and not rel.parts[0].endswith(".egg-info"):
                yield path


def _citations():
    found = []
    for path in sorted(set(_citing_files())):
        text = path.read_text(encoding="utf-8", errors="replace")
        for match in CITATION.finditer(text):
            line = text.count("\n", 0, match.start()) + 1
            found.append((f"{path.relative_to(ROOT)}:{line}", match.group(1), match.group(2)))
    return found


def _sections(page: Path) -> set[str]:
    return set(HEADING.findall(page.read_text(encoding="utf-8")))


def test_citations_exist():
    # The repository cites the pages in many places; finding none would mean the pattern broke.
    assert len(_citations()) > 50


def test_every_cited_section_exists():
    missing = []
    sections = {}
    for where, page, section in _citations():
        path = DOCS / page
        if not path.is_file():
            missing.append(f"{where}: docs/{page} does not exist")
            continue
        if page not in sections:
            sections[page] = _sections(path)
        if section not in sections[page]:
            missing.append(f"{where}: docs/{page} has no section {section}")
    assert not missing, "\n".join(missing)


def test_index_lists_every_page():
    index = (DOCS / "README.md").read_text(encoding="utf-8")
    listed = set(re.findall(r"\]\(([A-Za-z0-9_-]+\.md)\)", index))
    pages = {p.name for p in DOCS.glob("*.md")} - {"README.md"}
    assert pages <= listed, f"pages missing from docs/README.md: {sorted(pages - listed)}"
