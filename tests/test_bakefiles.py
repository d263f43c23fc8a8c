"""write_bake: a Python bake writes exactly the files the command line does."""

import doctest
import json

import pytest
from conftest import assert_same_outputs, files_in

from toonbake import bakefiles, procedural
from toonbake.bake import BakeSettings, bake
from toonbake.bakefiles import bake_paths, write_bake
from toonbake.meshio import load_mesh


def test_write_bake_writes_the_files_the_cli_writes(run, mesh_dir, tmp_path):
    high, low = mesh_dir / "relief.obj", mesh_dir / "quad.obj"
    r = run(
        "bake",
        high,
        "--low",
        low,
        "--size",
        32,
        "--max-distance",
        0.2,
        "--maps",
        "normals,tangent,ao",
        "--ao-rays",
        4,
        "--out-dir",
        tmp_path / "cli",
        "--depfile",
        tmp_path / "cli" / "relief.d",
        "--miss-mask",
        tmp_path / "cli" / "miss.png",
        "-q",
    )
    assert r.code == 0, r.err
    # As the CLI builds them: an absolute --max-distance leaves no fraction.
    settings = BakeSettings(
        size=32, max_distance=0.2, max_distance_fraction=0.0, maps=("normals", "tangent", "ao"), ao_rays=4
    )
    result = bake(load_mesh(high), low=load_mesh(low), settings=settings)
    folder = tmp_path / "py"
    # The CLI's inputs are spelled as it was given them: the same strings here.
    report = write_bake(
        result,
        folder,
        "relief",
        settings=settings,
        inputs={"high": str(high), "low": str(low)},
        depfile=tmp_path / "cli" / "py.d",
        miss_mask=folder / "miss.png",
    )
    names = [p.split("/")[-1] for p in bake_paths(folder, "relief", settings.maps).values()] + ["miss.png"]
    assert files_in(folder) == sorted(names)
    assert_same_outputs(tmp_path / "cli", folder, names)
    assert json.loads((folder / "relief.bake.json").read_text()) == report
    assert {"load_high", "rays", "write", "total"} - set(report["seconds"]) == {"load_high"}  # no loading timed here
    # Same targets (in this folder) and prerequisites as the command's depfile.
    cli_dep = (tmp_path / "cli" / "relief.d").read_text()
    assert (tmp_path / "cli" / "py.d").read_text() == cli_dep.replace(str(tmp_path / "cli"), str(folder))


def test_write_bake_without_inputs_records_none_and_leaves_nothing_on_failure(tmp_path):
    high = procedural.heightfield(lambda x, y: 0.0 * x, lambda x, y: (0.0 * x, 0.0 * y), 8)
    settings = BakeSettings(size=8, max_distance=0.2)
    result = bake(high, low=procedural.quad(), settings=settings)
    report = write_bake(result, tmp_path, "flat", settings=settings)
    assert report["inputs"] == {} and report["texels"]["covered"] == 64
    assert (tmp_path / "flat.low.obj").read_text().startswith("# toonbake ")
    (tmp_path / "blocked").write_text("a file where the folder should be")
    with pytest.raises(OSError):
        write_bake(result, tmp_path / "blocked", "flat", settings=settings)
    assert sorted(p.name for p in tmp_path.iterdir()) == [
        "blocked",
        "flat.bake.json",
        "flat.low.obj",
        "flat.normals.exr",
        "flat.normals.png",
    ]


def test_bakefiles_examples_run():
    assert doctest.testmod(bakefiles).failed == 0
