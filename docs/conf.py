"""Sphinx configuration of the cpgwalk documentation (built by scripts/docs)."""

import os
import sys

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), '_ext'))

project = 'cpgwalk'
author = 'the cpgwalk project'
copyright = '2025, %s' % author

extensions = [
    'myst_parser',
    'cpgwalk_reference',        # _ext/: the CLI and parameter references, from the code
]

source_suffix = {'.md': 'markdown'}
root_doc = 'index'
# reference/generated/ is written by cpgwalk_reference at every build and included by
# reference/cli.md and reference/parameters.md; figures/claims.md is included by
# science/claims.md (it is what `cpgwalk figures` writes, kept as it is written).
exclude_patterns = ['_build', 'reference/generated', 'figures/claims.md']

myst_enable_extensions = [
    'amsmath',          # \begin{aligned} ... blocks
    'dollarmath',       # $...$ and $$...$$
    'deflist',          # the option lists of the CLI reference
    'colon_fence',
]
# every heading up to this level gets an anchor, so [text](page.md#heading) is checked
myst_heading_anchors = 4
myst_dmath_double_inline = True

# `--json`, `--set` and "quotes" stay as written (no en dashes, no curly quotes): these
# pages are full of command lines
smartquotes = False

# warnings are errors (scripts/docs: -W --keep-going); -n: every reference must resolve
nitpicky = True
suppress_warnings = []

html_theme = 'alabaster'
html_title = 'cpgwalk: a CPG-controlled passive dynamic walker'
html_theme_options = {
    'description': 'Verdaasdonk et al. (2009) as a ROS 2 Jazzy workspace',
    'fixed_sidebar': True,
    'page_width': '1180px',
    'sidebar_width': '250px',
}
html_static_path = ['_static']
html_css_files = ['cpgwalk.css']
html_show_sourcelink = False
