"""Deflate by ISA-L: the one module that imports isal.

The PNG and EXR writers (:mod:`toonbake.pngfile`, :mod:`toonbake.exrfile`)
compress through here. ISA-L's deflate is 3-4x zlib's at its fastest
levels for a file no larger (bench/bench_io.py), and it releases the GIL,
so strips of one image, and the images of one bake, compress on every
core at once.
"""

from __future__ import annotations

from isal import isal_zlib

#: ISA-L deflate levels accepted (0 fastest, 3 smallest).
LEVELS = (0, 1, 2, 3)


def compressobj(level: int):
    """A streaming zlib-format compressor (``compress``/``flush``, as
    :func:`zlib.compressobj`'s) at ISA-L ``level``."""
    return isal_zlib.compressobj(level)


def compress(data, level: int) -> bytes:
    """``data`` as one zlib-format stream at ISA-L ``level``."""
    return isal_zlib.compress(data, level)
