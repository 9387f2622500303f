"""Every documentation path the project names exists, and the test suite does not reach into experiments/."""

from __future__ import annotations

import re

from conftest import ROOT

SOURCES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *sorted((ROOT / "src").rglob("*.py")),
           *sorted((ROOT / "tests").glob("*.py")), *sorted((ROOT / "benchmarks").glob("*.py")),
           *sorted((ROOT / "examples").glob("*.toml")), *sorted((ROOT / "experiments").rglob("*.*"))]


def test_every_named_docs_path_exists():
    """``docs/...`` paths in the README, the docs, the sources, tests, benchmarks and examples."""
    missing = []
    for f in SOURCES:
        for m in re.finditer(r"(?<![\w/.-])docs/[\w./-]*\w", f.read_text(errors="replace")):
            path = m.group(0)
            if not (ROOT / path).exists():
                missing.append(f"{f.relative_to(ROOT)}: {path}")
    assert not missing, missing


def test_relative_markdown_links_resolve():
    missing = []
    for f in [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md")), *sorted((ROOT / "experiments").rglob("*.md")),
              *sorted((ROOT / "benchmarks").rglob("*.md"))]:
        for target in re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", f.read_text()):
            if "://" in target or target.startswith("mailto:"):
                continue
            if not (f.parent / target).exists():
                missing.append(f"{f.relative_to(ROOT)}: {target}")
    assert not missing, missing


def test_the_suite_does_not_load_experiments():
    """experiments/ is outside the test suite: no test, source or benchmark file loads code from it."""
    pattern = re.compile(r"experiments[/.]\w+\.py|from experiments|import experiments|ROOT / \"experiments\"")
    me = __file__.rsplit("/", 1)[-1]
    offenders = [str(f.relative_to(ROOT)) for f in [*(ROOT / "tests").glob("*.py"), *(ROOT / "src").rglob("*.py"),
                                                    *(ROOT / "benchmarks").glob("*.py")]
                 if f.name != me and pattern.search(f.read_text())]
    assert not offenders, offenders


def test_performance_page_covers_every_benchmark():
    """docs/performance.md names every script under benchmarks/ (what it measures, its latest figures)."""
    page = (ROOT / "docs" / "performance.md").read_text()
    missing = [f.name for f in sorted((ROOT / "benchmarks").glob("*.py")) if f"`{f.name}`" not in page]
    assert not missing, missing
