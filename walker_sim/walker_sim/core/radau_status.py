"""Status codes of the Radau integrator (``radau_kernels.integrate``), with their meaning.

Plain ints, importable without compiling anything: the compiled kernels, the integrator's
Python front end and the gait watchdog all name them from here.
"""

ST_DONE = 0          # reached t_end
ST_TERMINAL = 1      # a terminal event fired (the walker: the hip fell below fall height)
ST_RECORDS = 2       # the requested number of recorded events was reached
ST_LOGFULL = 3       # the step log is full (drain it and call again)
ST_HMIN = -1         # step size fell below hmin (Newton or error test kept failing)
ST_MAXSTEPS = -2     # step budget of this call used up
ST_NAN = -3          # non-finite right-hand side, or an accepted step overflowed
ST_EVENTS = -4       # event budget used up (chattering)

STATUS_TEXT = {
    ST_DONE: 'reached the end time',
    ST_TERMINAL: 'a terminal event fired',
    ST_RECORDS: 'the requested number of recorded events was reached',
    ST_LOGFULL: 'the step log is full',
    ST_HMIN: 'the step size fell below its minimum',
    ST_MAXSTEPS: 'the step budget of the call was used up',
    ST_NAN: 'the right-hand side or the state became non-finite (NaN or inf)',
    ST_EVENTS: 'chattering: too many switching events in a short time',
}


def message(status: int) -> str:
    """What a status code means, in words."""
    return STATUS_TEXT.get(int(status), 'unknown status %d' % status)
