"""What a command writes and records: atomic output sets, JSON reports,
Make depfiles, input digests.

A command reserves a temporary file beside every output, writes them all,
and only when everything succeeded renames each into place. On any failure
or interruption (KeyboardInterrupt included) the temporaries are removed and
existing outputs are left exactly as they were.
"""

from __future__ import annotations

import hashlib
import json
import os
import tempfile

from toonbake.errors import OutputError


class OutputSet:
    """A set of output files that appear together or not at all.

    >>> import os, tempfile
    >>> folder = tempfile.mkdtemp()
    >>> with OutputSet() as out:
    ...     tmp = out.reserve(os.path.join(folder, "rock.txt"))  # a hidden name beside it
    ...     with open(tmp, "w") as fh:
    ...         _ = fh.write("baked")
    >>> os.listdir(folder)  # renamed into place when the block ended without an error
    ['rock.txt']
    """

    def __init__(self) -> None:
        self._pending: list[tuple[str, str]] = []

    def reserve(self, final: str | os.PathLike) -> str:
        """Create (empty) and return a temporary path for ``final``; same folder
        and extension, hidden name, so a rename is atomic and writers that
        choose the format by extension still work."""
        final = os.fspath(final)
        folder = os.path.dirname(os.path.abspath(final))
        if any(f == final for _, f in self._pending):
            raise OutputError(f"{final}: named twice as an output")
        try:
            os.makedirs(folder, exist_ok=True)
            stem, ext = os.path.splitext(os.path.basename(final))
            fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=f".tmp{ext}", dir=folder)
        except OSError as exc:
            raise OutputError(f"{final}: cannot write here ({exc.strerror or exc})") from None
        os.close(fd)
        self._pending.append((tmp, final))
        return tmp

    def commit(self) -> None:
        """Rename every temporary into place, keeping the usual file mode."""
        umask = os.umask(0)
        os.umask(umask)
        try:
            for tmp, final in self._pending:
                os.chmod(tmp, 0o666 & ~umask)
                os.replace(tmp, final)
        except OSError as exc:
            self.abort()
            raise OutputError(f"cannot move an output into place ({exc})") from None
        self._pending.clear()

    def abort(self) -> None:
        """Remove every temporary that is still pending."""
        for tmp, _ in self._pending:
            try:
                os.unlink(tmp)
            except FileNotFoundError:
                pass
        self._pending.clear()

    def __enter__(self) -> "OutputSet":
        return self

    def __exit__(self, exc_type, exc, tb) -> None:
        if exc_type is None:
            self.commit()
        else:
            self.abort()


def write_json(path: str, data: dict) -> None:
    """Deterministic JSON: sorted keys, two-space indent, trailing newline."""
    with open(path, "w", encoding="utf-8") as fh:
        json.dump(data, fh, indent=2, sort_keys=True, allow_nan=False)
        fh.write("\n")


def file_sha256(path: str | os.PathLike) -> str:
    """Hex SHA-256 of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _make_escape(path: str) -> str:
    # As gcc -MD writes: backslash-escape spaces and '#', double '$'.
    return path.replace("$", "$$").replace("#", "\\#").replace(" ", "\\ ")


def depfile_text(targets: list[str], prerequisites: list[str]) -> str:
    """A Make rule ``targets: prerequisites`` in gcc -MD style, with an empty
    rule per prerequisite (-MP) so a deleted input does not break the build."""
    lhs = " ".join(_make_escape(t) for t in targets)
    deps = list(dict.fromkeys(prerequisites))
    lines = [f"{lhs}:" + "".join(f" \\\n {_make_escape(d)}" for d in deps), ""]
    lines += [f"{_make_escape(d)}:\n" for d in deps]
    return "\n".join(lines)
