"""Process exit codes of the workspace's nodes and of `cpgwalk`, defined once.

Every executable (walker_sim, cpg, monitor, recorder) and every `cpgwalk` subcommand uses
these, so a code means the same thing wherever it comes from. README: "Exit codes".
"""

OK = 0              # done: the run finished (walked), the command succeeded
NO_GAIT = 1         # a result, not a failure: the walker fell or stalled, no gait found
BAD_ARGUMENTS = 2   # a bad argument or parameter: nothing was run (or the node refused it)
NODE_DIED = 3       # `cpgwalk run`: a node of the graph exited unexpectedly
NOT_CONNECTED = 4   # the graph did not connect (or no free ROS domain was found), or
                    # no Dask scheduler answered at `figures --scheduler ADDRESS`
NOT_VALID = 5       # the run finished but missed more deadlines than max_miss_fraction
                    # allows: its numbers are not the delayed model's (realtime mode)
TRANSITION_FAILED = 6  # `cpgwalk run --lifecycle`: a lifecycle transition of a node failed
INTERRUPTED = 130   # Ctrl-C / SIGTERM: stopped on request (128 + SIGINT)
PIPE_CLOSED = 141   # `cpgwalk`: the reader of stdout left (`| head`): the output was cut
                    # short, quietly (128 + SIGPIPE, as a Unix tool stopped by SIGPIPE)

MEANING = {
    OK: 'ok',
    NO_GAIT: 'the walker fell or stalled',
    BAD_ARGUMENTS: 'bad arguments',
    NODE_DIED: 'a node died',
    NOT_CONNECTED: 'the graph did not connect',
    NOT_VALID: 'too many deadline misses: the results are not the model\'s',
    TRANSITION_FAILED: 'a lifecycle transition failed',
    INTERRUPTED: 'interrupted',
    PIPE_CLOSED: 'the reader of the output left',
}
