"""Independent pieces of work in forked processes, one per core.

The stages that fork (the unwrap's option sets and packing variants, the
decimator's halves) call native code that holds the GIL (xatlas,
fast-simplification), so threads would take turns; a forked child shares
the parent's arrays for free and pickles back only its result. Children
must not start OpenMP thread pools the parent has started (GNU OpenMP is
not fork-safe): what runs in them is serial, or its pool is the child's own.
The parent may have other threads running (Embree's, a writer's); a child
only runs the item's native code and pickles its result, touching no lock
those threads could hold.
"""

from __future__ import annotations

import os
import pickle
import signal


def _pickled_error(exc: BaseException) -> bytes:
    """A forked child's exception for the parent to re-raise: itself when it
    survives pickling (toonbake's own errors, so a bad mesh still gets its
    one-line message), else a RuntimeError naming it."""
    try:
        data = pickle.dumps(("error", exc))
        pickle.loads(data)
        return data
    except Exception:
        return pickle.dumps(("error", RuntimeError(f"{type(exc).__name__}: {exc}")))


def forked_map(fn, items) -> list:
    """``[fn(x) for x in items]``, every item after the first in a forked
    child while this process does the first. For items that are
    independent and cost about the same (packing variants, a mesh's
    halves). The results are pickled back
    (they must not depend on which process made them: each is the same
    deterministic computation). A child that dies is redone here."""
    return list(_forked(fn, items))


def forked_chunks(fn, items):
    """:func:`forked_map` lazily, as many items at a time as there are
    cores: a consumer that stops early (closes the generator) leaves the
    later items undone and the running children killed, so speculative
    work only ever takes the otherwise idle cores."""
    width = max(1, os.cpu_count() or 1)
    for i in range(0, len(items), width):
        yield from _forked(fn, items[i : i + width])


def _forked(fn, items):
    """The generator behind :func:`forked_map`: every child forked at the
    first ``next``, the results then in order."""
    if len(items) < 2 or (os.cpu_count() or 1) < 2 or not hasattr(os, "fork"):
        for x in items:
            yield fn(x)
        return
    children = []
    try:
        for x in items[1:]:
            r, w = os.pipe()
            pid = os.fork()
            if pid == 0:  # the child: compute, send, leave without cleanup of the parent's state
                os.close(r)
                try:
                    try:
                        data = pickle.dumps(("ok", fn(x)))
                    except BaseException as exc:  # the parent re-raises it
                        data = _pickled_error(exc)
                    with os.fdopen(w, "wb") as fh:
                        fh.write(data)
                finally:
                    os._exit(0)
            os.close(w)
            children.append((pid, r))
        yield fn(items[0])
        for (pid, r), x in zip(children, items[1:]):
            with os.fdopen(r, "rb") as fh:
                data = fh.read()
            os.waitpid(pid, 0)
            children[children.index((pid, r))] = (None, None)
            status, value = pickle.loads(data) if data else ("died", None)
            if status == "error":
                raise value
            yield value if status == "ok" else fn(x)
    finally:
        for pid, r in children:
            if pid is not None:
                os.close(r)
                try:
                    os.kill(pid, signal.SIGKILL)
                    os.waitpid(pid, 0)
                except ProcessLookupError:
                    pass
