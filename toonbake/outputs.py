"""What a command writes and records: atomic output sets, output plans, JSON
reports, Make depfiles, input digests.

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

from toonbake.errors import OptionError, OutputError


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

    def __enter__(self) -> OutputSet:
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


class OutputPlan:
    """The files a command reads and writes, resolved before any work (model:
    rasterio's ``rio.helpers.resolve_inout``): one place for the refusal of an
    output named twice or naming an input, for ``--print-outputs`` (the
    outputs in order), the depfile's targets and prerequisites, and the
    inputs' digests for a sidecar.

    This is the library's, not the CLI's: a Python caller writing files has
    the same hazards (an output that overwrites an input), and
    :func:`toonbake.bakefiles.write_bake` records inputs the same way. Errors
    name ``param``, the Python parameter holding the main output (the command
    layer turns it into its flag).

    >>> plan = OutputPlan(param="output")
    >>> plan.read("rock.normals.png", "the input NORMALS")
    'rock.normals.png'
    >>> plan.write("rock.toon.png")
    'rock.toon.png'
    >>> plan.check()
    >>> plan.outputs
    ['rock.toon.png']
    >>> plan.write("rock.normals.png")
    'rock.normals.png'
    >>> plan.check()
    Traceback (most recent call last):
    ...
    toonbake.errors.OptionError: output: rock.normals.png is the input NORMALS
    """

    def __init__(self, *, param: str = "output") -> None:
        self.param = param
        self._inputs: list[tuple[str, str | None]] = []
        self._outputs: list[tuple[str, bool]] = []
        self._depfile: str | None = None
        self._digests: dict[str, str] = {}

    def read(self, path: str | os.PathLike | None, what: str | None = None) -> str | None:
        """Record an input (None: not given); ``what`` names it in the refusal
        of an output that would overwrite it [default: "one of the inputs"]."""
        if path is None:
            return None
        path = os.fspath(path)
        self._inputs.append((path, what))
        return path

    def write(self, path: str | os.PathLike | None, *, target: bool = True) -> str | None:
        """Record an output (None: not asked for); ``target`` False keeps it
        out of the depfile's targets (files that depend on no input)."""
        if path is None:
            return None
        path = os.fspath(path)
        self._outputs.append((path, target))
        return path

    def depfile(self, path: str | os.PathLike | None) -> str | None:
        """Record the Make depfile to write (an output, never a target)."""
        self._depfile = self.write(path, target=False)
        return self._depfile

    @property
    def inputs(self) -> list[str]:
        """The inputs in the order given, each once."""
        return list(dict.fromkeys(p for p, _ in self._inputs))

    @property
    def outputs(self) -> list[str]:
        """Every output in the order given (what ``--print-outputs`` prints)."""
        return [p for p, _ in self._outputs]

    @property
    def targets(self) -> list[str]:
        """The outputs a depfile lists as depending on the inputs."""
        return [p for p, target in self._outputs if target]

    def check(self) -> None:
        """OptionError naming :attr:`param` for an output named twice or
        naming an input (it would be lost)."""
        named = {}
        for path, what in self._inputs:
            named.setdefault(os.path.abspath(path), what or "one of the inputs")
        seen = set()
        for path in self.outputs:
            where = os.path.abspath(path)
            if where in named:
                raise OptionError(self.param, f"{path} is {named[where]}")
            if where in seen:
                raise OptionError(self.param, f"{path} is named twice as an output")
            seen.add(where)

    def digest(self, path: str | os.PathLike | None) -> dict | None:
        """``{"path", "sha256"}`` of an input for a sidecar (None: None);
        each file is hashed once."""
        if path is None:
            return None
        path = os.fspath(path)
        if path not in self._digests:
            self._digests[path] = file_sha256(path)
        return {"path": path, "sha256": self._digests[path]}

    def write_depfile(self, out: OutputSet, more_inputs=()) -> None:
        """Write the depfile (if one was asked for) through ``out``: the
        targets depend on every input, and on ``more_inputs`` (files found
        while working, e.g. ramp images)."""
        if self._depfile is None:
            return
        prerequisites = self.inputs + [p for p in more_inputs if p]
        with open(out.reserve(self._depfile), "w", encoding="utf-8") as fh:
            fh.write(depfile_text(self.targets, prerequisites))
