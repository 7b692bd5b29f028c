"""Where the workspace is, and the executables its build installed."""

import os


def root() -> str:
    """The workspace folder: ``$CPGWALK_ROOT``, else the checkout this package is in."""
    return os.environ.get('CPGWALK_ROOT') or os.path.dirname(os.path.dirname(
        os.path.dirname(os.path.abspath(__file__))))


def executable(pkg: str, exe: str) -> str:
    """``install/<pkg>/lib/<pkg>/<exe>``: what ``ros2 run <pkg> <exe>`` runs."""
    return os.path.join(root(), 'install', pkg, 'lib', pkg, exe)
