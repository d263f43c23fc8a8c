"""The library's exceptions.

Every failure the library foresees raises a :class:`ToonbakeError`. The
subclasses also derive from the matching builtin (``ValueError``,
``OSError``, ``MemoryError``) so callers that do not know toonbake can still
catch them the ordinary way. The command layer maps :class:`OptionError` to
exit status 2 (a bad value) and every other :class:`ToonbakeError` to 1.
"""

from __future__ import annotations


class ToonbakeError(Exception):
    """Base class of every error toonbake raises on purpose."""


class InputError(ToonbakeError, ValueError):
    """An input file is unreadable or its content is unusable."""


class MeshError(InputError):
    """A mesh file cannot be read or is not a usable triangle mesh."""


class ImageError(InputError):
    """An image cannot be read or written."""


class OptionError(ToonbakeError, ValueError):
    """An option's value is invalid; ``option`` names it (e.g. ``"--faces"``)."""

    def __init__(self, option: str, message: str):
        super().__init__(f"{option}: {message}")
        self.option = option

    def __reduce__(self):
        # Keep the two-argument signature picklable (results cross processes).
        return (type(self), (self.option, str(self).split(": ", 1)[1]))


class BudgetError(ToonbakeError, MemoryError):
    """The work would need more memory than the allowed budget."""


class BakeError(ToonbakeError):
    """The bake ran but its result is not acceptable (e.g. too many misses)."""


class OutputError(ToonbakeError, OSError):
    """An output file cannot be written."""
