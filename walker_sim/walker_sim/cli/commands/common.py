"""Output shared by the offline commands: a passive stride's line, a plot written after
the results."""

import sys

from cpgwalk_common import exit_codes


def print_stride(st):
    """The line of one stride of passive walking (passive, passive-walk)."""
    print('stride %3d  t=%8.3f s  S=%.5f m  T=%.5f s  v=%.5f m/s' % (st.index, st.t_start,
                                                                   st.S, st.T, st.v),
          flush=True)


def write_plot(option, path, draw):
    """draw(path) once the results are printed; a failure is one line on stderr and exit
    BAD_ARGUMENTS (the results stay printed). Returns None on success, else the code."""
    try:
        draw(path)
    except Exception as e:       # matplotlib and the OS raise many kinds; all mean the same
        print('cpgwalk: error: %s %s: the plot could not be written (the results above '
              'stand): %s: %s' % (option, path, type(e).__name__, e), file=sys.stderr)
        return exit_codes.BAD_ARGUMENTS
    return None
