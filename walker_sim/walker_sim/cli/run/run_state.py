"""Which ROS domain a running `cpgwalk run` is on, for the commands of another shell (no
ROS import).

`cpgwalk run` picks a free domain when ``ROS_DOMAIN_ID`` is unset, so a second shell
(``cpgwalk param``, ``cpgwalk record``) would look on domain 0 and find nothing. While it
runs, `cpgwalk run` keeps a small JSON file ``run-<pid>.json`` (its pid, the domain, when
it started, its log folder) in :func:`state_dir`; the other commands read the files of
the runs that are still alive (:func:`running`) when ``ROS_DOMAIN_ID`` is not set. A file
left by a run that was killed is recognised by its pid (gone, or reused by a process that
started at another time) and removed.
"""

import json
import os
import time
from typing import List, Optional, Tuple

STATE_DIR_ENV = 'CPGWALK_STATE_DIR'       # where the files go (default: see state_dir)


class DomainError(ValueError):
    """ROS_DOMAIN_ID is not a number, or it is unset and several runs are alive."""


def state_dir(environ=None) -> str:
    """``$CPGWALK_STATE_DIR``, else ``$XDG_RUNTIME_DIR/cpgwalk`` (a per-user tmpfs, emptied
    at logout), else ``~/.cache/cpgwalk/runs``."""
    environ = os.environ if environ is None else environ
    if environ.get(STATE_DIR_ENV):
        return environ[STATE_DIR_ENV]
    runtime = environ.get('XDG_RUNTIME_DIR', '')
    if runtime and os.path.isdir(runtime):
        return os.path.join(runtime, 'cpgwalk')
    return os.path.join(os.path.expanduser('~'), '.cache', 'cpgwalk', 'runs')


def _start_ticks(pid: int) -> Optional[int]:
    """When process ``pid`` started (clock ticks since boot, /proc/PID/stat field 22);
    None where there is no /proc or no such process."""
    try:
        with open('/proc/%d/stat' % pid) as fh:
            stat = fh.read()
        return int(stat.rsplit(')', 1)[1].split()[19])
    except (OSError, ValueError, IndexError):
        return None


def write(domain: int, log_dir: str, environ=None, pid: Optional[int] = None) -> str:
    """Announce this run (atomically: a reader sees no file or the whole file); returns
    the file's path for :func:`remove`, or '' when it could not be written (the run goes
    on: only the other shells' look-up is lost)."""
    pid = os.getpid() if pid is None else pid
    folder = state_dir(environ)
    path = os.path.join(folder, 'run-%d.json' % pid)
    tmp = path + '.tmp'
    try:
        os.makedirs(folder, mode=0o700, exist_ok=True)
        with open(tmp, 'w') as fh:
            json.dump({'pid': pid, 'domain': int(domain), 'started': time.time(),
                       'start_ticks': _start_ticks(pid), 'log_dir': log_dir}, fh)
        os.replace(tmp, path)
    except OSError:
        return ''
    return path


def remove(path: str) -> None:
    if path:
        try:
            os.unlink(path)
        except OSError:
            pass


def _alive(entry: dict) -> bool:
    pid = entry.get('pid')
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        pass                        # alive, another user's: its start time tells
    ticks = entry.get('start_ticks')
    return ticks is None or _start_ticks(pid) in (None, ticks)


def running(environ=None) -> List[dict]:
    """The runs still alive, oldest first (files of dead runs are removed)."""
    folder = state_dir(environ)
    try:
        names = sorted(n for n in os.listdir(folder)
                       if n.startswith('run-') and n.endswith('.json'))
    except OSError:
        return []
    out = []
    for name in names:
        path = os.path.join(folder, name)
        try:
            with open(path) as fh:
                entry = json.load(fh)
        except (OSError, ValueError):
            continue
        if not isinstance(entry, dict) or not isinstance(entry.get('domain'), int):
            continue
        if _alive(entry):
            out.append(entry)
        else:
            remove(path)
    return sorted(out, key=lambda e: e.get('started', 0.0))


def describe(entry: dict) -> str:
    return 'domain %d (cpgwalk run, pid %d, started %s)' % (
        entry['domain'], entry['pid'],
        time.strftime('%H:%M:%S', time.localtime(entry.get('started', 0.0))))


def domain_to_use(environ=None) -> Tuple[int, str]:
    """(the ROS domain to attach to, where it came from): ``ROS_DOMAIN_ID`` when set, else
    that of the one `cpgwalk run` alive, else 0 (ROS's default); :class:`DomainError` when
    several runs are alive and ROS_DOMAIN_ID does not choose. ``ROS_DOMAIN_ID`` itself is
    checked for its range by rclpy; :class:`DomainError` when it is not a number."""
    environ = os.environ if environ is None else environ
    text = environ.get('ROS_DOMAIN_ID', '').strip()
    if text:
        try:
            return int(text), 'from ROS_DOMAIN_ID'
        except ValueError:
            raise DomainError('ROS_DOMAIN_ID = %r is not allowed; allowed: an integer '
                              'from 0 to 232, or unset' % environ['ROS_DOMAIN_ID'])
    runs = running(environ)
    if len(runs) == 1:
        return runs[0]['domain'], 'that of the cpgwalk run of pid %d' % runs[0]['pid']
    if runs:
        raise DomainError('several cpgwalk runs are on: %s; choose one with ROS_DOMAIN_ID=N'
                          % ', '.join(describe(r) for r in runs))
    return 0, 'ROS_DOMAIN_ID unset and no cpgwalk run of yours is running'
