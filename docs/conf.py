"""Sphinx configuration of the slungload documentation (`make docs`): the conventions, the
API reference and the example gallery, whose examples run during the build."""

import sys
from pathlib import Path

# gallery_support, named below by its import path so that the configuration pickles.
sys.path.insert(0, str(Path(__file__).resolve().parent))

project = "slungload"
author = "slungload developers"
extensions = ["sphinx.ext.autodoc", "sphinx.ext.autosummary", "numpydoc", "myst_parser", "sphinx_gallery.gen_gallery"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
templates_path = ["api/_templates"]
exclude_patterns = ["_build"]
autosummary_generate = True
autodoc_default_options = {"members": True, "show-inheritance": True, "ignore-module-all": True}
autodoc_member_order = "bysource"
# Public names are documented where they are defined; the subpackages' re-exports would
# describe each object twice.
autosummary_imported_members = False
numpydoc_show_class_members = False
myst_heading_anchors = 3
html_theme = "alabaster"

sphinx_gallery_conf = {
    "examples_dirs": "../examples",
    "gallery_dirs": "gallery",
    # Every example runs, not only files named plot_*.
    "filename_pattern": r"\.py$",
    "within_subsection_order": "gallery_support.ExampleOrder",
    "image_scrapers": ("matplotlib", "gallery_support.held_figures"),
    "download_all_examples": False,
    "backreferences_dir": None,
}
