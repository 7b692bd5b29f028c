"""numba's on-disk cache, shared by every checkout of the same kernel sources.

numba's own locator for ``NUMBA_CACHE_DIR`` files a module's compiled kernels under a hash
of the module's absolute folder, so a second clone of the workspace (a CI run, a fresh
checkout elsewhere) finds nothing and compiles every kernel again: a minute or two of a
core in every fresh clone's setup. :class:`WorkspaceCacheLocator` files them under the
folder's path inside the workspace instead (``CPGWALK_ROOT``; ``build/walker_sim/...`` is
the same in every clone). ``scripts/env.sh`` points ``NUMBA_CACHE_DIR`` at a folder of the
user's cache keyed by the kernel sources and the venv, and names this class first in
``NUMBA_CACHE_LOCATOR_CLASSES``; a file outside the workspace gets numba's own locators.

Nothing else changes: numba still checks each cached kernel against its source file's
content (its stamp is a hash of the file) and against the machine it was compiled for.
"""

import os

from numba.core import caching, config


class WorkspaceCacheLocator(caching._SourceFileBackedLocatorMixin, caching._CacheLocator):
    """Under ``NUMBA_CACHE_DIR``, the source file's folder relative to ``CPGWALK_ROOT``
    (its separators as underscores): the same in every clone of the workspace."""

    def __init__(self, py_func, py_file, subpath):
        self._py_file = py_file
        self._lineno = py_func.__code__.co_firstlineno
        self._cache_path = os.path.join(config.CACHE_DIR, subpath)

    def get_cache_path(self):
        return self._cache_path

    @classmethod
    def from_function(cls, py_func, py_file):
        root = os.environ.get('CPGWALK_ROOT')
        if not config.CACHE_DIR or not root or not os.path.exists(py_file):
            return None
        folder = os.path.dirname(os.path.abspath(py_file))
        rel = os.path.relpath(folder, os.path.abspath(root))
        if rel == os.pardir or rel.startswith(os.pardir + os.sep) or os.path.isabs(rel):
            return None                 # not in the workspace: numba's own locators
        self = cls(py_func, py_file, 'ws_' + rel.replace(os.sep, '_'))
        try:
            self.ensure_cache_path()
        except OSError:
            return None
        return self
