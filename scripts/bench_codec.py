"""The node path's CDR costs per message, this checkout's codec against an earlier one.

Run with ``scripts/cpgwalk python scripts/bench_codec.py [--before REV] [--repeat N]``
(about 20 s). ``--before`` is a git revision whose fast CDR module is the reference
(default ``5d00880``, where it was ``cpgwalk_common/cdr.py``; older revisions had it at
``cpg_controller/cpg_controller/ros/cdr.py``, found too). Times the four calls a
lockstep period makes, as the nodes make them: walker_sim encodes one JointState and
decodes two HipEffortCommands; each CPG decodes the JointState and encodes its command.
The two codecs are timed in alternation, ``--repeat`` rounds of ``--number`` calls in CPU time
of this process, and the best round of each is kept (the machine is shared: the minimum is
the least disturbed). Prints microseconds per
call and the ratio after/before (1.00: the same speed).
"""

import argparse
import importlib.util
import os
import subprocess
import sys
import tempfile
import time
import timeit

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
OLD_PATHS = ('cpgwalk_common/cpgwalk_common/cdr.py', 'cpg_controller/cpg_controller/ros/cdr.py')


def module_at(rev):
    """The fast CDR module as it was at git revision ``rev``, imported from a temp file."""
    for path in OLD_PATHS:
        res = subprocess.run(['git', '-C', ROOT, 'show', '%s:%s' % (rev, path)],
                             capture_output=True)
        if res.returncode == 0:
            break
    else:
        sys.exit('bench_codec: no CDR module at %s (looked for %s)' % (rev, ', '.join(OLD_PATHS)))
    fd, tmp = tempfile.mkstemp(suffix='_cdr_%s.py' % rev)
    with os.fdopen(fd, 'wb') as fh:
        fh.write(res.stdout)
    spec = importlib.util.spec_from_file_location('cdr_%s' % rev, tmp)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    os.unlink(tmp)
    return mod


def calls(cdr):
    """{name: zero-argument callable} of the node path's four calls with codec ``cdr``."""
    names = ('left_hip', 'right_hip')
    js_enc = cdr.JointStateEncoder(names)
    js_dec = cdr.JointStateDecoder(names)
    cmd_enc = cdr.HipEffortCommandEncoder('left_hip')
    cmd_dec = cdr.HipEffortCommandDecoder('left_hip')
    pos, vel, eff = [0.1, -0.2], [1.5, -1.25], [0.01, 0.02]
    js = js_enc.encode(1_234_567_890_123, pos, vel, eff)
    cmd = cmd_enc.encode(1_234_567_890_123, 1234, 0.0125, 1_234_566_890_123, 1233,
                         1_234_567_000_000, 1_234_567_100_000)
    return {
        'JointState encode (walker_sim)': lambda: js_enc.encode(1_234_567_890_123, pos,
                                                                 vel, eff),
        'JointState decode (CPG)': lambda: js_dec.decode(js),
        'HipEffortCommand encode (CPG)': lambda: cmd_enc.encode(
            1_234_567_890_123, 1234, 0.0125, 1_234_566_890_123, 1233, 1_234_567_000_000,
            1_234_567_100_000),
        'HipEffortCommand decode (walker_sim)': lambda: cmd_dec.decode(cmd),
    }


def best_us(fn, number, repeat):
    # CPU time of this process: a shared machine's other jobs do not count, only the
    # caches and clock they leave us
    return min(timeit.repeat(fn, number=number, repeat=repeat,
                             timer=time.process_time)) / number * 1e6


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split('\n')[0])
    ap.add_argument('--before', default='5d00880', help='git revision of the reference')
    ap.add_argument('--repeat', type=int, default=40, help='rounds per codec')
    ap.add_argument('--number', type=int, default=5000, help='calls per round')
    args = ap.parse_args(argv)
    from cpgwalk_common.codec import cdr as after
    before = module_at(args.before)
    old, new = calls(before), calls(after)
    for name in old:                    # the same bytes and values both ways
        assert old[name]() == new[name](), name
    t_old = {k: float('inf') for k in old}
    t_new = dict(t_old)
    for _ in range(args.repeat):        # alternate, so a load change hits both
        for k in old:
            t_old[k] = min(t_old[k], best_us(old[k], args.number, 1))
            t_new[k] = min(t_new[k], best_us(new[k], args.number, 1))
    print('%-38s %10s %10s %8s' % ('per call [us]', args.before, 'now', 'now/old'))
    for k in old:
        print('%-38s %10.3f %10.3f %8.3f' % (k, t_old[k], t_new[k], t_new[k] / t_old[k]))
    s_old, s_new = sum(t_old.values()), sum(t_new.values())
    print('%-38s %10.3f %10.3f %8.3f' % ('the four calls, summed', s_old, s_new,
                                          s_new / s_old))
    return 0


if __name__ == '__main__':
    sys.exit(main())
