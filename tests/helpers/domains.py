"""ROS domains for tests: leased, so no two tests share one, on this host.

A test that talks ROS (an in-process node, a `cpgwalk run`, a node executable) takes a
domain from :func:`lease_domain` (the ``domain`` fixture of conftest does this) and gives
it back when it ends. A lease is an exclusive ``flock`` on one file per domain in a folder
shared by everything on this host that runs these tests: the pytest-xdist workers of a
session, and other sessions at the same time (another worktree, CI). The kernel drops the
lock when its holder exits, so a crashed test never leaves a domain taken.

The ids come from :data:`FIRST` .. :data:`LAST` (102 .. 232): ``cpgwalk run`` without
``ROS_DOMAIN_ID`` picks its own among 1 .. 101 (``orchestrate.free_domain``), and 232 is
the largest id the DDS port mapping allows. Leases go round the range (a shared counter)
rather than back to the lowest free id, so a domain is not reused the moment it is given
back, while the last test's processes may still be exiting.
"""

import contextlib
import fcntl
import os
import tempfile
import time

FIRST = 102      #: the smallest id a test uses (above what `cpgwalk run` picks for itself)
LAST = 232       #: the largest ROS_DOMAIN_ID (the DDS port mapping allows no more)

#: The folder of the lock files (one per host; CPGWALK_TEST_DOMAIN_DIR overrides it).
LOCK_DIR = os.environ.get('CPGWALK_TEST_DOMAIN_DIR') or os.path.join(
    tempfile.gettempdir(), 'cpgwalk-test-domains')


class DomainLease:
    """One domain held by this process until :meth:`release` (or its exit)."""

    def __init__(self, domain: int, fd: int):
        self.domain = domain
        self._fd = fd

    def release(self):
        if self._fd is not None:
            os.close(self._fd)      # closing the file drops its flock
            self._fd = None


def _open(name):
    return os.open(os.path.join(LOCK_DIR, name), os.O_RDWR | os.O_CREAT, 0o666)


def _try_lock(fd) -> bool:
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return True
    except BlockingIOError:
        return False


def _next_from(counter_fd) -> int:
    os.lseek(counter_fd, 0, os.SEEK_SET)
    text = os.read(counter_fd, 32).decode(errors='replace').strip()
    try:
        k = int(text)
    except ValueError:
        return FIRST
    return k if FIRST <= k <= LAST else FIRST


def _write_next(counter_fd, k):
    os.lseek(counter_fd, 0, os.SEEK_SET)
    os.ftruncate(counter_fd, 0)
    os.write(counter_fd, b'%d\n' % k)


def _lease_once():
    """A lease on the first free domain from the shared counter on, or None if all are
    taken. The counter file's own lock makes the scan one at a time host-wide."""
    counter = _open('next')
    try:
        fcntl.flock(counter, fcntl.LOCK_EX)
        start = _next_from(counter)
        n = LAST - FIRST + 1
        for i in range(n):
            d = FIRST + (start - FIRST + i) % n
            fd = _open('%d.lock' % d)
            if _try_lock(fd):
                _write_next(counter, FIRST + (d - FIRST + 1) % n)
                os.ftruncate(fd, 0)
                os.write(fd, b'%d\n' % os.getpid())     # who holds it, for a person looking
                return DomainLease(d, fd)
            os.close(fd)
        return None
    finally:
        os.close(counter)       # drops the counter's lock


def lease_domain(timeout: float = 300.0) -> DomainLease:
    """A domain of its own for the caller; waits (up to ``timeout`` s) while all 131 are
    held by other tests."""
    os.makedirs(LOCK_DIR, exist_ok=True)
    with contextlib.suppress(OSError):
        os.chmod(LOCK_DIR, 0o1777)       # other users' test runs share the folder
    t0 = time.monotonic()
    while True:
        lease = _lease_once()
        if lease is not None:
            return lease
        if time.monotonic() - t0 > timeout:
            raise RuntimeError('no free ROS domain in %d..%d for %g s (all leased in %s)'
                               % (FIRST, LAST, timeout, LOCK_DIR))
        time.sleep(0.5)


@contextlib.contextmanager
def leased_domain():
    """``with leased_domain() as d:`` a domain id for the block (for fixtures of a wider
    scope than a test)."""
    lease = lease_domain()
    try:
        yield lease.domain
    finally:
        lease.release()


def env_for(domain: int) -> dict:
    """This process's environment with ``domain`` as ROS_DOMAIN_ID and discovery limited
    to this host: what a child process of a test gets."""
    env = dict(os.environ)
    env['ROS_DOMAIN_ID'] = str(domain)
    env['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    return env
