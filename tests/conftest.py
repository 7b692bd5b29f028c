"""Shared pytest settings."""

import os
import subprocess

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CPGWALK = os.path.join(ROOT, 'scripts', 'cpgwalk')


def pytest_configure(config):
    # rclpy's interface parser imports lark 0.12, which uses a module deprecated in 3.11
    config.addinivalue_line('filterwarnings',
                            'ignore:module .sre_.* is deprecated:DeprecationWarning')


@pytest.fixture
def cpgwalk():
    """Run scripts/cpgwalk with arguments; returns the CompletedProcess (text)."""
    def run(*args, timeout=600, cwd=None):
        return subprocess.run([CPGWALK, *args], capture_output=True, text=True,
                              timeout=timeout, cwd=cwd or '/')
    return run
