"""The ``toonbake`` command group and the one place errors become exit codes.

Exit status (cli.md): 0 success; 2 usage error (bad option or value);
1 any other failure. A failure prints a single line ``toonbake: error: ...``
on stderr; the traceback only with ``--debug``.
"""

from __future__ import annotations

import os
import signal
import sys
import traceback
from typing import NoReturn

import click

from toonbake import __version__
from toonbake_cli import bake, billboard, export, preview, shade, sweep, view


class _Interrupted(BaseException):
    """SIGTERM/SIGHUP, raised like KeyboardInterrupt so outputs are cleaned up."""


def _on_signal(signum, frame):
    raise _Interrupted(signum)


@click.group(context_settings={"help_option_names": ["-h", "--help"], "max_content_width": 100})
@click.version_option(__version__, "--version", prog_name="toonbake", message="%(prog)s %(version)s")
@click.option("--debug", is_flag=True, help="Show the Python traceback of a failure.")
@click.pass_context
def cli(ctx: click.Context, debug: bool) -> None:
    """Bake normal maps from high-poly meshes and shade them as cartoons.

    Run `toonbake COMMAND --help` for a command's options.
    """
    ctx.meta["toonbake.debug"] = debug


cli.add_command(bake.bake)
cli.add_command(billboard.billboard)
cli.add_command(export.export)
cli.add_command(preview.preview)
cli.add_command(shade.shade)
cli.add_command(sweep.sweep)
cli.add_command(view.view)


def _fail(message: str, code: int) -> NoReturn:
    click.echo(f"toonbake: error: {message}", err=True)
    sys.exit(code)


def main(argv: list[str] | None = None) -> None:
    """Console-script entry point."""
    from toonbake.errors import OptionError, ToonbakeError

    for sig in (signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _on_signal)
    args = sys.argv[1:] if argv is None else argv
    debug = "--debug" in args
    try:
        code = cli.main(args=args, prog_name="toonbake", standalone_mode=False)
    except click.exceptions.Exit as exc:
        sys.exit(exc.exit_code)
    except click.UsageError as exc:
        hint = f" (see 'toonbake {exc.ctx.info_name} --help')" if exc.ctx and exc.ctx.parent else ""
        _fail(exc.format_message().replace("\n", " ") + hint, 2)
    except click.ClickException as exc:
        if debug and exc.__cause__ is not None:  # a library OptionError, named by its flag
            traceback.print_exception(exc.__cause__)
        _fail(exc.format_message(), exc.exit_code)
    except (KeyboardInterrupt, click.Abort, _Interrupted):
        _fail("interrupted; no output written", 130)
    except Exception as exc:
        if debug:
            traceback.print_exc()
        if isinstance(exc, OptionError):  # outside a command's run (commands name the flag)
            _fail(str(exc), 2)
        if isinstance(exc, ToonbakeError):
            _fail(str(exc), 1)
        if isinstance(exc, MemoryError):
            _fail("out of memory (lower --size or --samples)", 1)
        if isinstance(exc, OSError):
            name = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            _fail(f"{name}{exc.strerror or exc}", 1)
        _fail(f"internal error: {type(exc).__name__}: {exc} (rerun with --debug for details)", 1)
    code = code if isinstance(code, int) else 0
    if argv is None and code == 0:
        _finish()
    sys.exit(code)


def _finish() -> None:
    """End the process of a command that succeeded (the console script's)
    now: its outputs are renamed into place and its worker processes
    joined, and the interpreter's own teardown (freeing a bake's hundreds
    of MB of arrays and numba's loaded machine code, module by module)
    costs 0.3-0.6 s of the process's time for nothing. Falls back to the
    ordinary exit when the output streams cannot be flushed."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
    except (OSError, ValueError):
        return
    os._exit(0)


if __name__ == "__main__":
    main()
