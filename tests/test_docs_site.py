"""The documentation site's sources (``make docs`` builds them; this checks what a build relies on, fast).

``docs/conf.py`` replaces one exact line of ``docs/index.md`` by the README, the README's
``docs/...`` links must name pages that exist, and every tutorial must be a MyST notebook
that myst-nb executes (a jupytext header with a Python kernel and at least one code cell).
"""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]
DOCS = ROOT / "docs"
TUTORIALS = sorted((DOCS / "tutorials").glob("*.md"))


def test_index_has_the_line_conf_replaces_by_the_readme():
    conf = (DOCS / "conf.py").read_text()
    line = re.search(r'^README_INCLUDE = "(.+)"$', conf, flags=re.M).group(1).replace("\\n", "\n")
    assert line in (DOCS / "index.md").read_text()


def test_readme_links_into_docs_name_existing_pages():
    links = re.findall(r"\]\(docs/([^)#]+)", (ROOT / "README.md").read_text())
    assert links, "the README links no docs/ page"
    missing = sorted({p for p in links if not (DOCS / p).is_file()})
    assert not missing, f"README links docs/ pages that do not exist: {missing}"


def test_three_tutorials():
    assert len(TUTORIALS) >= 3, [p.name for p in TUTORIALS]


@pytest.mark.parametrize("path", TUTORIALS, ids=lambda p: p.name)
def test_tutorial_is_an_executable_myst_notebook(path):
    text = path.read_text()
    header = re.match(r"---\n(.*?)\n---\n", text, flags=re.S)
    assert header, f"{path.name}: no front matter"
    assert "format_name: myst" in header.group(1) and re.search(r"name: python3", header.group(1))
    assert "```{code-cell} ipython3" in text
    assert re.search(r"^# Tutorial \d", text, flags=re.M), f"{path.name}: no '# Tutorial N' title"
