"""argparse types that check a number where it is typed: each raises
``argparse.ArgumentTypeError`` with a message that opens with the option's name and says
what is allowed ("--rtol = 0 is out of range; allowed: 0 < rtol < 1e-2"), the form of the
command line's one-line errors (exit code 2). Used by ``cli.validators`` and by the
benchmarks' own options (``bench.arguments``), which sit below the command line."""

import argparse
import math


def float_in(name, allowed='a finite number', ok=None):
    """argparse type: a finite float for which ok(v) holds; the message says what is
    allowed, e.g. float_in('--rtol', '0 < rtol < 1e-2', lambda v: 0 < v < 1e-2)."""
    def conv(text):
        try:
            v = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError('%s = %r is not a number; allowed: %s'
                                             % (name, text, allowed))
        if not math.isfinite(v):
            raise argparse.ArgumentTypeError('%s = %s is not finite; allowed: %s'
                                             % (name, text, allowed))
        if ok is not None and not ok(v):
            raise argparse.ArgumentTypeError('%s = %s is out of range; allowed: %s'
                                             % (name, text, allowed))
        return v
    return conv


def finite_float(name):
    """argparse type: any finite float."""
    return float_in(name)


def positive(name, unit=''):
    """argparse type: a finite float > 0; ``unit`` (e.g. ' s') follows the bound."""
    return float_in(name, '%s > 0%s' % (name.lstrip('-').replace('-', '_'), unit),
                    lambda v: v > 0.0)


def int_at_least(name, low):
    """argparse type: an integer >= ``low``."""
    def conv(text):
        try:
            n = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError('%s = %r is not an integer; allowed: an integer '
                                             '>= %d' % (name, text, low))
        if n < low:
            raise argparse.ArgumentTypeError('%s = %d is out of range; allowed: an integer '
                                             '>= %d' % (name, n, low))
        return n
    return conv
