"""The one module that imports numba: the decorators toonbake's compiled
kernels use, with the project's settings written once.

Kernels are compiled on their first call and cached on disk
(``cache=True``), so a second process loads machine code instead of
recompiling. numba caches beside the source when that folder is writable
and otherwise (a read-only site-packages) in its user-wide cache,
``$NUMBA_CACHE_DIR`` or ``~/.cache/numba``.

``nogil=True`` everywhere: kernels release the GIL, so the bake's
overlapped stages (rasterising beside scene upload, writing EXR and PNG
together) run truly in parallel.
"""

from __future__ import annotations

import numba

prange = numba.prange


def kernel(fn=None, *, parallel: bool = False, fastmath: bool = False):
    """``@kernel`` / ``@kernel(parallel=True)``: numba ``njit`` with
    ``cache=True, nogil=True``. ``fastmath`` stays off by default: outputs
    must match the numpy reference to the last bit where tests say so."""

    def wrap(f):
        return numba.njit(cache=True, nogil=True, parallel=parallel, fastmath=fastmath)(f)

    return wrap(fn) if fn is not None else wrap


def threads() -> int:
    """The number of threads parallel kernels use."""
    return numba.get_num_threads()
