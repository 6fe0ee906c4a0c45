"""Sphinx configuration of the femcell book (``make docs``; MyST Markdown pages).

Everything comes from Debian's packages (python3-sphinx, python3-myst-parser, furo,
libjs-mathjax), installed by ``make setup``. The book is built by the system interpreter
(``/usr/bin/python3 -m sphinx``: Debian's Sphinx, MyST and markdown-it as one set); the source
tree goes first on ``sys.path`` below, so the API reference imports this femcell. Generated parts
(the API reference, the scene keys, the command-line reference and every measurement table)
come from ``docs/_ext/femcell_docs.py`` and the scripts in ``tools/``; nothing there runs a
solver.
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
ROOT = DOCS.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tools"), str(DOCS / "_ext")]

project = "femcell"
author = "the femcell developers"
copyright = "2026, the femcell developers"

extensions = [
    "myst_parser",
    "sphinx.ext.autodoc",
    "sphinx.ext.napoleon",
    "sphinx.ext.mathjax",
    "femcell_docs",
]
source_suffix = {".md": "markdown"}
root_doc = "index"
exclude_patterns = ["_build", "README.md"]
myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence", "deflist"]
myst_heading_anchors = 3
# Straight quotes: the book quotes TOML values and code, where a curly quote is a typo.
smartquotes = False
# Headings are the link targets between pages; duplicate words in tables are not.
suppress_warnings = ["myst.header"]

autodoc_member_order = "bysource"
autodoc_typehints = "description"
autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
napoleon_google_docstring = True
napoleon_numpy_docstring = False
# Attributes: as fields of the class, not as attribute entries that dataclass members repeat.
napoleon_use_ivar = True

html_theme = "furo"
html_title = "femcell"
html_static_path = ["_static"]
html_css_files = ["femcell.css"]
html_show_sourcelink = False
html_last_updated_fmt = None

# MathJax from Debian's libjs-mathjax (2.7), copied into the build: the book reads offline and
# needs no CDN. Only the parts the TeX input and CommonHTML output load are copied (~1.5 MB).
MATHJAX_SYSTEM = Path("/usr/share/javascript/mathjax")
MATHJAX_PARTS = (
    "MathJax.js",
    "config/TeX-AMS_CHTML.js",
    "jax/input/TeX",
    "jax/output/CommonHTML",
    "jax/element",
    "extensions",
    "fonts/HTML-CSS/TeX/woff",
)
mathjax_path = "mathjax/MathJax.js?config=TeX-AMS_CHTML"
mathjax2_config = {"showMathMenu": False, "messageStyle": "none"}
# MyST's own MathJax set-up is for MathJax 3 (it marks pages tex2jax_ignore and configures v3's
# processHtmlClass); MathJax 2 finds Sphinx's \( \) and \[ \] spans by itself.
myst_update_mathjax = False


def _copy_mathjax(app, exception) -> None:
    if exception is not None or app.builder.format != "html":
        return
    target = Path(app.outdir) / "_static" / "mathjax"
    for part in MATHJAX_PARTS:
        src, dst = MATHJAX_SYSTEM / part, target / part
        if src.is_dir():
            shutil.copytree(src, dst, dirs_exist_ok=True)
        else:
            dst.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(src, dst)


def setup(app) -> None:
    if not (MATHJAX_SYSTEM / "MathJax.js").is_file():
        raise RuntimeError(f"{MATHJAX_SYSTEM}/MathJax.js missing: install libjs-mathjax (make apt)")
    app.connect("build-finished", _copy_mathjax)
