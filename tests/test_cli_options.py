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
