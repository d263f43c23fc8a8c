"""The shared CLI layer: library parameter names become the command's flags in one place."""

import click
import pytest

from toonbake.errors import OptionError
from toonbake_cli.options import Command, OptionUsageError, flag_for


@click.command(cls=Command)
@click.argument("normals", metavar="NORMALS")
@click.option("-o", "--output", "output")
@click.option("--filter", "filter_")
@click.option("--edge-step")
@click.option("--raise", "raise_", nargs=2)
def toy(normals, output, filter_, edge_step, raise_):
    if raise_:
        raise OptionError(*raise_)


@pytest.mark.parametrize(
    "name, flag",
    [
        ("output", "-o"),  # the flag as the command first spells it
        ("edge_step", "--edge-step"),
        ("normals", "NORMALS"),  # an argument: its metavar
        ("filter", "--filter"),  # the click parameter is filter_
        ("curvature_threshold", "--curvature-threshold"),  # not this command's: the dashed name
    ],
)
def test_flag_for(name, flag):
    assert flag_for(toy, name) == flag


def test_library_option_errors_become_usage_errors_naming_the_flag():
    with pytest.raises(OptionUsageError) as info:
        toy.main(["in.png", "--raise", "output", "a.jpg: unknown output extension"], standalone_mode=False)
    assert info.value.exit_code == 2
    assert info.value.format_message() == "-o: a.jpg: unknown output extension"
    assert isinstance(info.value.__cause__, OptionError) and info.value.__cause__.param == "output"


def test_option_error_reads_for_python_users_and_pickles():
    import pickle

    err = OptionError("edge_step", "must be a positive number of texels, not -1")
    assert str(err) == "edge_step: must be a positive number of texels, not -1"
    again = pickle.loads(pickle.dumps(err))
    assert (again.param, again.detail, str(again)) == (err.param, err.detail, str(err))


class FakeTerminal:
    """A text stream that says it is a terminal (and one that says not)."""

    def __init__(self, tty=True):
        self.tty, self.parts = tty, []

    def isatty(self):
        return self.tty

    def write(self, text):
        self.parts.append(text)

    def flush(self):
        pass

    @property
    def text(self):
        return "".join(self.parts)


def test_progress_on_a_terminal_shows_percent_done_and_an_eta():
    import time

    from toonbake_cli.options import Progress

    term = FakeTerminal()
    progress = Progress(False, delay=0, interval=0, stream=term)
    progress("casting rays")
    time.sleep(0.05)
    progress("casting rays", done=25, total=100)
    progress("casting rays", done=50, total=100)
    progress("writing", done=1, total=4)
    progress.close()
    lines = term.text.split("\n")
    assert len(lines) == 3 and lines[2] == ""  # one line per stage
    drawn = lines[0].split("\r")
    assert drawn[0] == "toonbake: casting rays ..."
    assert "25%" in drawn[1] and "ETA" in drawn[1]
    assert "50%" in drawn[2] and "ETA 0 s" in drawn[2]  # 50 ms for half: about as long again
    assert drawn[-1].startswith("toonbake: casting rays done (")
    assert "writing  25%, ETA" in lines[1] and "writing done" in lines[1]


@pytest.mark.parametrize("tty,quiet", [(False, False), (True, True)])
def test_progress_is_silent_off_a_terminal_and_under_quiet(tty, quiet):
    from toonbake_cli.options import Progress

    term = FakeTerminal(tty)
    progress = Progress(quiet, delay=0, interval=0, stream=term)
    progress("casting rays")
    progress("casting rays", done=50, total=100)
    progress.close()
    assert term.text == ""


def test_the_cli_bake_draws_progress_on_a_pty(tmp_path):
    # A real terminal: the bake's stages and its ray count, redrawn in place.
    import os
    import pty
    import subprocess
    import sys

    from toonbake import procedural
    from toonbake.meshio import write_obj

    write_obj(tmp_path / "high.obj", procedural.icosphere(4))
    primary, secondary = pty.openpty()
    cmd = [
        sys.executable,
        "-c",
        "from toonbake_cli.main import main; main()",
        "bake",
        str(tmp_path / "high.obj"),
        "--faces",
        "300",
        "--size",
        "256",
        "--out-dir",
        str(tmp_path),
    ]
    env = dict(os.environ, TOONBAKE_PROGRESS_DELAY="0")
    proc = subprocess.run(
        cmd, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=secondary, env=env, timeout=300
    )
    os.close(secondary)
    out = b""
    while True:
        try:
            chunk = os.read(primary, 1 << 16)
        except OSError:
            break
        if not chunk:
            break
        out += chunk
    os.close(primary)
    text = out.decode()
    assert proc.returncode == 0, text
    assert "toonbake: casting rays 100%" in text
    assert "toonbake: writing" in text and "\r" in text
