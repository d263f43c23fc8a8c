"""The library's exceptions.

Every failure the library foresees raises a :class:`ToonbakeError`. The
subclasses also derive from the matching builtin (``ValueError``,
``OSError``, ``MemoryError``) so callers that do not know toonbake can still
catch them the ordinary way. The command layer maps :class:`OptionError` to
exit status 2 (a bad value), naming its own flag for the error's Python
parameter, and every other :class:`ToonbakeError` to 1.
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
    """A parameter's value is invalid.

    ``param`` names the Python parameter at fault (``"edge_step"``, the
    keyword of the function called) and ``detail`` says what is wrong, so
    ``str(err)`` reads ``"edge_step: must be ..."``. The command layer maps
    ``param`` to its own flag (``--edge-step``) in one place; the library
    never spells command-line flags.
    """

    def __init__(self, param: str, detail: str):
        super().__init__(f"{param}: {detail}")
        self.param = param
        self.detail = detail

    def __reduce__(self):
        # Keep the two-argument signature picklable (results cross processes).
        return (type(self), (self.param, self.detail))


class BudgetError(ToonbakeError, MemoryError):
    """The work would need more memory than the allowed budget."""


class BakeError(ToonbakeError):
    """The bake ran but its result is not acceptable (e.g. too many misses)."""


class OutputError(ToonbakeError, OSError):
    """An output file cannot be written."""
