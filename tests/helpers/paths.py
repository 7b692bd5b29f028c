"""Where things are: the repository, scripts/cpgwalk and the installed node executables."""

import os

#: the repository's top folder (this file is tests/helpers/paths.py)
ROOT = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
#: the command line entry point, as a user runs it
CPGWALK = os.path.join(ROOT, 'scripts', 'cpgwalk')


def installed(package, executable):
    """The path of a node executable of the colcon workspace (install/PKG/lib/PKG/EXE)."""
    return os.path.join(ROOT, 'install', package, 'lib', package, executable)
