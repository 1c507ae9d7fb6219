"""The project speaks of itself by versions, dates and commands: no account of how its work was organised.

Every text file of the tree that a user reads (README, CHANGELOG, docs, recipes, scripts, the package with its
checkpoints' reports, the tests) is scanned for phrasings such as "<work unit> 12" or "this <work unit>". The words
are assembled at run time so that this file does not match itself.
"""

from __future__ import annotations

import re
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
_W = "sess" + "ion"
PATTERN = re.compile(
    rf"\b{_W}s?[ -]?\d+|\b(this|that|previous|earlier|next|last|a later|one) {_W}\b|\b{_W}[- ]\d+'s|\b{_W}'s (work|tables|install)",
    re.IGNORECASE,
)
SUFFIXES = {".md", ".py", ".yaml", ".yml", ".json", ".sh", ".txt", ".toml", ".cfg"}
ROOTS = ["README.md", "CHANGELOG.md", "Makefile", "mkdocs.yml", "pyproject.toml", "docs", "lime_sim", "recipes",
         "scripts", "tests", "scenes"]


def offending_lines(text: str) -> list[str]:
    """The lines of ``text`` that speak of the project's work units."""
    return [ln.strip() for ln in text.splitlines() if PATTERN.search(ln)]


def _files():
    for r in ROOTS:
        p = REPO / r
        if p.is_file():
            yield p
        elif p.is_dir():
            for f in sorted(p.rglob("*")):
                if f.is_file() and (f.suffix in SUFFIXES or f.name == "Makefile") and f.stat().st_size < 5_000_000:
                    yield f


def test_the_checker_finds_planted_phrases():
    planted = [f"In {_W} 13 the tables were rewritten.", f"as {_W.title()}-12 measured", f"this {_W} made it faster",
               f"the {_W}-13 tables", f"a previous {_W} recorded 0.56"]
    for text in planted:
        assert offending_lines(text) == [text], text
    clean = ['@pytest.fixture(scope="session")', "a session-long backend", "the versions of v11 (2026-12-23)",
             "`lime-sim navigate --episodes 30`"]
    for text in clean:
        assert offending_lines(text) == [], text


def test_no_file_of_the_tree_speaks_of_work_units():
    bad = []
    for f in _files():
        try:
            text = f.read_text(encoding="utf-8")
        except UnicodeDecodeError:
            continue
        bad += [f"{f.relative_to(REPO)}: {ln[:120]}" for ln in offending_lines(text)]
    assert not bad, "phrasings about how the work was organised:\n" + "\n".join(bad[:40])
