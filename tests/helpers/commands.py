"""`cpgwalk` as a test runs it: as a child process (:func:`run_cpgwalk`, what the
``cpgwalk`` fixture hands out) or in-process (:func:`cli`, faster, with pytest's capsys)."""

import subprocess

from .paths import CPGWALK


def run_cpgwalk(*args, timeout=600, cwd=None, env=None):
    """scripts/cpgwalk ARGS from ``cwd`` (default /: no file of the repository found by
    accident); the CompletedProcess, text."""
    return subprocess.run([CPGWALK, *args], capture_output=True, text=True,
                          timeout=timeout, cwd=cwd or '/', env=env)


def cli(capsys, *args):
    """`cpgwalk ARGS` in-process: (exit code, stdout, stderr)."""
    from walker_sim.cli.main import main
    try:
        code = main([str(a) for a in args])
    except SystemExit as e:
        code = e.code
    out, err = capsys.readouterr()
    return code, out, err
