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

import contextlib
import sys

import numba

prange = numba.prange


def _start_without_blas() -> None:
    """Build numba's CPU target now, without its BLAS probe.

    Building the target (on the first kernel call otherwise) imports
    numba's array maths, which imports ``scipy.linalg.cython_blas`` only to
    learn whether ``np.dot`` can be compiled: 0.3 s of a 5 s bake, and no
    kernel here uses BLAS (``np.dot``, ``@`` or ``np.linalg`` in a kernel
    would now fail to compile, loudly). The module is hidden only while the
    target is built; scipy stays importable for everything else. Where
    scipy.linalg is loaded already, nothing is hidden."""
    key = "scipy.linalg.cython_blas"
    hide = key not in sys.modules
    if hide:
        sys.modules[key] = None  # import of a None entry raises ImportError
    try:
        numba.core.registry.cpu_target.target_context.refresh()
    except AttributeError:  # another numba's internals: its first call builds it, as before
        pass
    finally:
        if hide and sys.modules.get(key, 0) is None:
            del sys.modules[key]


_start_without_blas()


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


#: numba's type system, for :func:`external` signatures.
types = numba.types


def external(name: str, signature):
    """A C function callable from kernels as ``name`` with numba
    ``signature``. Kernels refer to it by that symbol name, not by address,
    so they cache like any other; :func:`bind` must give the name its
    address in each process before any such kernel is compiled or loaded
    from the cache (LLVM resolves the symbol then: unbound, the process
    aborts)."""
    return numba.types.ExternalFunction(name, signature)


def bind(name: str, address: int) -> None:
    """Resolve the symbol ``name`` of :func:`external` to ``address`` (a C
    function pointer) in this process."""
    import llvmlite.binding as llvm  # numba's own code generator

    llvm.add_symbol(name, address)


def _cached_signatures(dispatcher) -> list:
    """The signatures of ``dispatcher`` that its on-disk cache holds for
    this machine and this source (numba's cache index; [] where its
    internals differ)."""
    try:
        cache = dispatcher._cache
        index = cache._cache_file._load_index()
        codegen = dispatcher.targetctx.codegen()
        return [key[0] for key in index if cache._index_key(key[0], codegen) == key]
    except Exception:  # another numba's internals: the first calls load them, as before
        return []


def load_cached(dispatchers) -> None:
    """Load the cached machine code of ``dispatchers`` now (only signatures
    the cache holds: nothing is compiled)."""
    for dispatcher in dispatchers:
        for sig in _cached_signatures(dispatcher):
            try:
                dispatcher.compile(sig)
            except Exception:  # its first call loads (or compiles) it, as before
                pass


@contextlib.contextmanager
def preloading(dispatchers):
    """Within the block, a thread loads the cached machine code of
    ``dispatchers`` (numba does it at each one's first call otherwise: about
    8 ms a kernel, 30 ms for the first parallel one). For a block that
    waits (on a forked process, say) with a core to spare: at 2048^2 the
    bake's trace kernels loaded during its wait for the low mesh took
    0.25 s off the whole process (median of 6 alternating runs). Only
    signatures the cache holds are loaded, so nothing is compiled; the
    thread is joined when the block ends."""
    import threading

    thread = threading.Thread(target=load_cached, args=(list(dispatchers),), name="toonbake-preload", daemon=True)
    thread.start()
    try:
        yield
    finally:
        thread.join()
