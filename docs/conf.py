# Copyright 2026 softarm developers
# SPDX-License-Identifier: Apache-2.0
"""Sphinx configuration of the softarm documentation (``make docs``; rosdoc2 builds the same
site for a ROS package)."""
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE.parent), str(HERE / '_ext')]

import softarm_model  # noqa: E402

project = 'softarm'
author = 'softarm developers'
copyright = '2026, softarm developers (Apache-2.0)'
release = version = softarm_model.__version__

extensions = ['myst_parser', 'sphinx.ext.autodoc', 'numpydoc', 'softarm_docs']
source_suffix = {'.rst': 'restructuredtext', '.md': 'markdown'}
exclude_patterns = ['_build', 'generated']   # generated/: included by performance.md
myst_heading_anchors = 3
myst_enable_extensions = ['colon_fence']
autodoc_member_order = 'bysource'
autodoc_typehints = 'none'          # the signatures and numpydoc sections carry them
numpydoc_show_class_members = False
numpydoc_validation_checks = set()
suppress_warnings = ['myst.xref_missing']   # repository paths written as links
html_theme = 'alabaster'
html_title = f'softarm {release}'
