"""Sphinx configuration of the quasivel documentation site (``make docs``).

The site is the README (with its table of the paper's equations in the code), every
``docs/*.md`` page (a glob toctree, so a new page appears without editing the index),
tutorials as MyST Markdown notebooks executed at build time (``docs/tutorials/``), and
an API reference generated from the numpydoc docstrings: one page for the public API
``quasivel.__all__`` and one page per public module, written into ``docs/api/generated/``
by :func:`write_api_pages` each time the site is built.  ``make docs`` builds with
``-W --keep-going -n``: any warning, an unresolved cross-reference included, fails it.
"""

from __future__ import annotations

import importlib
import inspect
import os
import pkgutil
import re
import sys
from pathlib import Path

from sphinx.util.nodes import make_refnode

HERE = Path(__file__).parent
sys.path.insert(0, str(HERE.parent / "src"))
os.environ.setdefault("MPLBACKEND", "Agg")

import quasivel  # noqa: E402

project = "quasivel"
author = "the quasivel authors"
copyright = "the quasivel authors, MIT licence"
release = version = quasivel.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "myst_nb",
]

# Sources: Markdown pages and notebooks through myst-nb (which registers the .md
# parser of myst-parser), reStructuredText for the API pages.
source_suffix = {".rst": "restructuredtext", ".md": "myst-nb", ".ipynb": "myst-nb"}
exclude_patterns = ["_build", "**.ipynb_checkpoints", "README.md"]
root_doc = "index"

# MyST: the `#anchor` links between the pages (`sweeps.md#the-uncertainty-spec`).
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath", "colon_fence"]
# No warning is suppressed: a link to a file outside the site (`../src/...`) is a warning, so the
# pages name such files as code (`benchmarks/README.md`); the README's own links: include_readme.
suppress_warnings: list[str] = []

# Notebooks: executed at every build, so they run against the code as it is; a failing
# cell, or one slower than the timeout (s), fails the build.  The compiled kernel comes
# from quasivel's one Numba cache (quasivel._cache), so only a first build compiles it.
nb_execution_mode = "force"
nb_execution_timeout = 300
nb_execution_raise_on_error = True
nb_execution_show_tb = True
nb_merge_streams = True

# Autodoc and numpydoc: the docstrings carry the types, so the signatures do not.
autodoc_typehints = "none"
autodoc_member_order = "bysource"
autodoc_default_options = {"show-inheritance": True, "special-members": "__call__"}
autosummary_generate = False
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# -n (nitpicky): every cross-reference must resolve; the outside libraries have no
# inventory here (no network at build time), so references into them are not checked.
nitpicky = True
nitpick_ignore_regex = [
    (r"py:.*", r"(.*\.)?_[A-Za-z].*"),  # private names (quasivel.sim._kernel, _WINDOW) are not documented
    (r"py:func", r".*_cmd"),  # click commands: click objects, which autodoc leaves out (their reference is --help)
    (r"py:.*", r"(plotly|distributed|fmpy|control|cffi|playwright|bokeh|pyarrow|numpy|np|scipy|pathlib|click|"
               r"pydantic|numba|matplotlib|collections|typing|dask|enum|concurrent|sqlite3|dataclasses|abc|os|io|"
               r"builtins|rclpy|rosbags|nav_msgs|geometry_msgs|builtin_interfaces|std_msgs|diagnostic_msgs)(\..*)?"),
    (r"py:class", r"(ndarray|ArrayLike|NDArray|Path|Callable|Sequence|Mapping|Iterable|Iterator|Any|"
                  r"BaseModel|Figure|Generator|Enum|Exception|ValueError|float|int|str|bool|dict|list|tuple)"),
]

html_theme = "alabaster"
html_theme_options = {"page_width": "1180px", "sidebar_width": "250px"}
html_title = f"quasivel {release}"
html_static_path: list[str] = []


# --------------------------------------------------------------------------- API pages

def public_modules() -> list[str]:
    """Every public module of the package (no leading underscore in any part of its name)."""
    names = []
    for info in pkgutil.walk_packages(quasivel.__path__, prefix="quasivel."):
        if any(part.startswith("_") for part in info.name.split(".")):
            continue
        names.append(info.name)
    return sorted(names)


def _kind(obj) -> str:
    if inspect.isclass(obj):
        return "autoclass"
    if callable(obj):
        return "autofunction"
    return "autodata"


def write_api_pages(out: Path) -> None:
    """Write the API pages: ``quasivel.rst`` for ``quasivel.__all__``, one page per public module.

    Every object is documented once, where it is defined (``quasivel.model.vehicle.Vehicle``);
    the page of ``quasivel.__all__`` is a table of links to those, so every
    cross-reference has one target.
    """
    out.mkdir(parents=True, exist_ok=True)
    for old in out.glob("*.rst"):
        old.unlink()
    lines = ["quasivel", "========", "", ".. automodule:: quasivel", "   :no-members:", "",
             "The public API, ``quasivel.__all__`` (``import quasivel as qv``; ``qv.NAME``).",
             "Each name links to its documentation in the module that defines it.", "",
             ".. autosummary::", ""]
    for name in quasivel.__all__:
        obj = getattr(quasivel, name)
        if inspect.ismodule(obj):  # the submodule of the same name (quasivel.sim.simulate), loaded first
            obj = vars(obj)[name]
        home = getattr(obj, "__module__", None)
        if home is None or not hasattr(importlib.import_module(home), name):
            home = _data_home(name)
        lines.append(f"   ~{home.removeprefix('quasivel.')}.{name}")
    lines.append("")
    (out / "quasivel.rst").write_text("\n".join(lines))

    for modname in public_modules():
        try:
            importlib.import_module(modname)
        except Exception as exc:  # a module that needs an optional dependency
            raise RuntimeError(f"docs: cannot import {modname}: {exc}") from exc
        lines = [modname, "=" * len(modname), "", f".. automodule:: {modname}", "   :members:",
                 "   :undoc-members:", "   :ignore-module-all:", ""]
        (out / f"{modname}.rst").write_text("\n".join(lines))


def _data_home(name: str) -> str:
    """The module that defines the data member ``quasivel.NAME`` (a dict, a tuple: no ``__module__``)."""
    value = getattr(quasivel, name)
    if inspect.ismodule(value):
        value = vars(value)[name]
    for modname in public_modules():
        mod = importlib.import_module(modname)
        if mod.__dict__.get(name) is value and "#: " in inspect.getsource(mod).split(f"\n{name} =")[0][-400:]:
            return modname
    for modname in public_modules():
        if importlib.import_module(modname).__dict__.get(name) is value:
            return modname
    raise RuntimeError(f"docs: no module defines quasivel.{name}")


write_api_pages(HERE / "api" / "generated")


# --------------------------------------------------------------------------- docstring text

_LITERAL = re.compile(r"(``.+?``|:[a-z:]+:`[^`]*`|`[^`]*`_?)")


def escape_bars(app, what, name, obj, options, lines) -> None:
    """Escape ``|`` outside literals: the docstrings write ``|error|`` for an absolute value,
    which reStructuredText would read as a substitution reference."""
    for i, line in enumerate(lines):
        if "|" in line:
            parts = _LITERAL.split(line)
            lines[i] = "".join(p if j % 2 else p.replace("|", "\\|") for j, p in enumerate(parts))


def resolve_by_suffix(app, env, node, contnode):
    """Resolve a Python reference written as the code imports it.

    A docstring says ``:meth:`Scenario.simulate``` in a module that imports ``Scenario``,
    or ``:class:`quasivel.Result``` for the public name; the object is documented once,
    where it is defined (``quasivel.sim.scenarios.Scenario.simulate``).  The reference goes to
    the one documented object whose full name ends with the target, dropping the target's
    leading components until one matches; a target that stays ambiguous or unknown is
    left to the warning.
    """
    if node.get("refdomain") != "py":
        return None
    domain = env.get_domain("py")
    parts = node["reftarget"].lstrip("~.").split(".")
    for k in range(len(parts)):
        tail = ".".join(parts[k:])
        types = domain.objtypes_for_role(node["reftype"]) or ()
        found = [full for full, entry in domain.objects.items()
                 if (full == tail or full.endswith("." + tail)) and entry.objtype in types]
        if len(found) == 1:
            entry = domain.objects[found[0]]
            return make_refnode(app.builder, node["refdoc"], entry.docname, entry.node_id, contnode, found[0])
        if found:
            return None
    return None


README = HERE.parent / "README.md"
#: The line of index.md that the README's text replaces (see :func:`include_readme`).
README_INCLUDE = "```{include} ../README.md\n```"
#: Links of the README to files at the top of the repository, and the page of the site that shows each.
README_FILES = {"CHANGELOG.md": "changelog.md"}


def include_readme(app, docname, source) -> None:
    """Put the README into the index page, its links rewritten for the site.

    The README links ``docs/X.md`` (from the top of the repository, as GitHub shows it); the
    site's pages are ``X.md``; ``CHANGELOG.md`` is the page ``changelog.md``.
    """
    if docname != root_doc:
        return
    if README_INCLUDE not in source[0]:
        raise RuntimeError(f"docs/index.md: the line {README_INCLUDE!r} is missing")
    text = re.sub(r"\]\(docs/", "](", README.read_text())
    for name, page in README_FILES.items():
        text = text.replace(f"]({name})", f"]({page})")
    source[0] = source[0].replace(README_INCLUDE, text)
    app.env.note_dependency(str(README))


def setup(app):
    app.connect("source-read", include_readme)
    app.connect("autodoc-process-docstring", escape_bars, priority=400)
    app.connect("missing-reference", resolve_by_suffix)
