"""Sphinx configuration of the bfnn-cosim documentation site (``make docs``)."""

from __future__ import annotations

import importlib
import sys
import warnings
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

DOCS = Path(__file__).parent
ROOT = DOCS.parent
sys.path[:0] = [str(ROOT), str(DOCS)]

from importlib.metadata import version as _version  # noqa: E402

project = "bfnn-cosim"
author = "the bfnn-cosim developers"
copyright = "2026, the bfnn-cosim developers"
release = _version("bfnn-cosim")
version = ".".join(release.split(".")[:2])

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
    "numpydoc",
    "sphinx_gallery.gen_gallery",
    "_docstring_sections",
]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "api/generated/*.examples", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5"]
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
suppress_warnings = ["myst.header"]  # a page's sections may start below its title's level

html_theme = "pydata_sphinx_theme"
html_title = "bfnn-cosim"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2}

autosummary_generate = True
# numpydoc's signature hook parses raw docstrings too; the block sections it does not know are rendered by
# _docstring_sections
warnings.filterwarnings("ignore", message="Unknown section (Ports|Events|Class Attributes)")
autodoc_default_options = {"members": False}
autodoc_typehints = "none"          # the numpydoc sections carry the types, with units and shapes
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False

# The public API: every name a package exports in __all__, one page each (written at build time, so a new
# public name appears without editing the docs).
API = {
    "blocks": "The engine: blocks, diagrams, simulation, linearization, operating points",
    "blocks.library": "The standard library of blocks",
    "blocks.stability": "Stability proofs, regions of attraction and counterexamples",
    "blocks.estimate": "Parameter estimation",
    "blocks.optimize": "Response optimization",
    "blocks.requirements": "Requirements for response optimization",
    "blocks.sensitivity": "Sensitivity analysis",
    "blocks.errors": "The errors of the engine",
    "fmu": "FMU export, import, SSP and co-simulation",
    "bfnn_blocks": "The paper as blocks",
}


def _write_api_pages(app, config) -> None:
    out = DOCS / "api"
    out.mkdir(exist_ok=True)
    written = []
    for modname, title in API.items():
        try:
            mod = importlib.import_module(modname)
        except ImportError:
            continue                      # an optional part that this version does not have
        names = list(getattr(mod, "__all__", []))
        names = [n for n in names if not isinstance(getattr(mod, n, None), type(sys))]  # not submodules
        if not names:
            continue
        lines = [f"``{modname}``", "=" * (len(modname) + 4), "", title + ".", "",
                 f".. currentmodule:: {modname}", "", ".. autosummary::", "   :toctree: generated", ""]
        lines += [f"   {n}" for n in sorted(names, key=str.lower)]
        (out / f"{modname}.rst").write_text("\n".join(lines) + "\n")
        written.append(modname)
    index = ["API reference", "=============", "", "Every public name, with its numpydoc docstring.", "",
             ".. toctree::", "   :maxdepth: 1", ""] + [f"   {m}" for m in written]
    (out / "index.rst").write_text("\n".join(index) + "\n")
    # named, not found: an incremental build's environment does not know pages written since the last one
    config.autosummary_generate = [f"api/{m}.rst" for m in written]


sphinx_gallery_conf = {
    "examples_dirs": str(ROOT / "examples"),
    "gallery_dirs": "auto_examples",
    "filename_pattern": r".*\.py$",
    "image_scrapers": ("matplotlib", "_gallery_hooks.png_files"),
    "reset_argv": "_gallery_hooks.reset_argv",
    "download_all_examples": False,
    "remove_config_comments": True,
    "abort_on_example_error": True,
    "min_reported_time": 1,
}


def setup(app):
    app.connect("config-inited", _write_api_pages)
