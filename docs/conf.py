"""Sphinx configuration of the coverage-opt documentation (``make docs``)."""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MPLBACKEND", "Agg")

import coverage_opt  # noqa: E402

project = "coverage-opt"
author = "the coverage-opt developers"
copyright = "the coverage-opt developers"
release = version = coverage_opt.__version__

extensions = [
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
]

exclude_patterns = ["_build", "gallery/README.txt", "formats/examples"]
templates_path = ["_templates"]
html_static_path = []
html_theme = "alabaster"
html_theme_options = {"description": "Multicamera viewpoint planning", "fixed_sidebar": True}
html_title = f"coverage-opt {release}"
nitpicky = False

# -- API reference -----------------------------------------------------------------------
# api.rst lists every module of the three import packages, so that a new module is in
# the reference without editing the docs; it is written here, before Sphinx reads it.
_PACKAGES = {"coverage_opt": "The library", "solvers": "Solvers",
             "problems": "Problems: scenes, poses, point clouds, instances"}


def _write_api_page() -> None:
    import importlib
    import pkgutil

    out = ["API reference", "=============", "",
           "Generated from the docstrings, one page per module. The common names are also",
           "available from the top level of :mod:`coverage_opt` (``solve``, ``make_scene``,",
           "``build_instance``, ``Instance``, ``evaluate``, ...).", ""]
    for pkg, title in _PACKAGES.items():
        mod = importlib.import_module(pkg)
        names = [pkg] + sorted(m.name for m in pkgutil.walk_packages(mod.__path__, pkg + ".")
                               if not m.name.endswith("__main__"))
        out += [title, "-" * len(title), "", ".. autosummary::", "   :toctree: generated", ""]
        out += [f"   {n}" for n in names] + [""]
    text = "\n".join(out)
    page = Path(__file__).with_name("api.rst")
    if not page.exists() or page.read_text() != text:
        page.write_text(text)


_write_api_page()
autosummary_generate = True
autosummary_imported_members = False
autosummary_ignore_module_all = True
autodoc_default_options: dict = {}
autodoc_typehints = "none"
autodoc_inherit_docstrings = False  # third-party docstrings (gymnasium) are not ours to vouch for
autodoc_member_order = "bysource"
autodoc_mock_imports: list[str] = []
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_validation_checks: set[str] = set()
numpydoc_xref_param_type = False

# -- gallery -----------------------------------------------------------------------------
sphinx_gallery_conf = {
    "examples_dirs": "gallery",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "download_all_examples": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "abort_on_example_error": True,
    "show_memory": False,
    "matplotlib_animations": False,
    "reference_url": {"coverage_opt": None},
}

# -- docstrings: the conventions are documented in conventions.rst --------------------
# Docstrings written against the developers' convention sections ("section 5" of the
# model) are pointed at the matching part of the conventions page.
_SECTIONS = {"1": "conv-scene", "2": "conv-pose", "3": "conv-visibility",
             "4": "conv-motion", "5": "conv-problem", "6": "conv-interpolation",
             "7": "conv-metrics", "8": "formats", "9": "cli"}
_SEC_RE = re.compile(r"\bSPEC sections? (\d)(?:(?: to |, | and )(\d))?(?: keys)?")


def _conventions(match: re.Match) -> str:
    refs = [f":ref:`{_SECTIONS[n]}`" for n in match.groups() if n and n in _SECTIONS]
    return "the project's conventions (" + ", ".join(refs) + ")" if refs else \
        "the project's conventions"


def _rewrite(app, what, name, obj, options, lines):
    for i, line in enumerate(lines):
        if "SPEC" in line:
            line = _SEC_RE.sub(_conventions, line)
            lines[i] = re.sub(r"\bSPEC\b", "the project's conventions", line)


def setup(app):
    app.connect("autodoc-process-docstring", _rewrite, priority=400)
