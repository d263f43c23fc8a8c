"""The sample Makefile as a user's asset build would run it (small sizes)."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from conftest import assert_same_outputs

SAMPLES = Path(__file__).resolve().parents[1] / "samples"
SMALL = ["SIZE=64", "SCALE=small", "FRAMES=4"]

# The whole sample set takes minutes on two cores: slow; test_make.py keeps a
# small Makefile (one bake, one shade) in the default run.
pytestmark = [pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed"), pytest.mark.slow]


def make(folder, *args, check=True):
    tool = f"{sys.executable} -m toonbake_cli.main"
    cmd = ["make", "-C", str(folder), f"TOONBAKE={tool}", f"PYTHON={sys.executable}", *SMALL, *args]
    r = subprocess.run(cmd, capture_output=True, text=True)
    if check and r.returncode != 0:
        raise AssertionError(f"{' '.join(cmd)} failed:\n{r.stdout}\n{r.stderr}")
    return r


def copy_samples(tmp_path, name="samples"):
    dst = tmp_path / name
    shutil.copytree(SAMPLES, dst, ignore=shutil.ignore_patterns("build"))
    return dst


def snapshot(build):
    return {str(p.relative_to(build)): p.stat().st_mtime_ns for p in build.rglob("*") if p.is_file()}


def commands(stdout):
    return [line for line in stdout.splitlines() if "toonbake_cli.main" in line or "generate.py" in line]


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    folder = copy_samples(tmp_path_factory.mktemp("a"))
    make(folder, "-j2")
    return folder


def test_everything_builds(built):
    b = built / "build"
    for sample in ("bricks", "rock", "part"):
        for suffix in (
            "normals.exr",
            "normals.png",
            "low.obj",
            "bake.json",
            "two-tone.png",
            "cool-warm.png",
            "sunset.png",
            "packed.png",
            "sweep.png",
            "sweep.apng",
        ):
            assert (b / f"{sample}.{suffix}").is_file(), f"{sample}.{suffix}"
        assert sorted(p.name for p in (b / f"{sample}-sweep").iterdir()) == [
            f"{sample}.{k:04d}.png" for k in range(4)
        ] + [f"{sample}.sweep.json"]
    for name in (
        "part.front.png",
        "part.front.two-tone.png",
        "part.front.two-tone-b.png",
        "rock.views.png",
        "rock.impostor.png",
    ):
        assert (b / name).is_file(), name
    # The multi-object prop baked with bake groups, the mossy rock with its colour.
    for name in (
        "prop.normals.png",
        "prop.three-tone.png",
        "prop.preview.png",
        "mossy.albedo.png",
        "mossy.albedo.exr",
        "mossy.toon.png",
        "mossy.preview.png",
    ):
        assert (b / name).is_file(), name
    groups = json.loads((b / "prop.bake.json").read_text())["groups"]
    assert [(g["low"], g["high"]) for g in groups] == [
        ("Slab_low", ["Slab_high"]),
        ("Stone_low", ["Stone_high"]),
        ("Crystal_low", ["Crystal_high"]),
    ]
    assert all(g["texels"] > 0 for g in groups)
    assert not [p for p in b.rglob(".*") if p.is_file()], "temporary files left behind"


def test_a_second_make_does_nothing(built):
    before = snapshot(built / "build")
    r = make(built)
    assert commands(r.stdout) == []
    assert make(built, "-q", check=False).returncode == 0
    assert snapshot(built / "build") == before


def test_touching_a_ramp_rebuilds_only_what_depends_on_it(built):
    b = built / "build"
    ramp = b / "ramp-sunset.png"
    t = max(p.stat().st_mtime for p in b.rglob("*")) + 10  # newer than every output
    os.utime(ramp, (t, t))
    # A dry run says the same and stops (no restart loop on included depfiles).
    dry = subprocess.run(
        [
            "make",
            "-n",
            "-C",
            str(built),
            f"TOONBAKE={sys.executable} -m toonbake_cli.main",
            f"PYTHON={sys.executable}",
            *SMALL,
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    before = snapshot(b)
    r = make(built)
    ran = commands(r.stdout)
    assert commands(dry.stdout) == ran
    shades = [c for c in ran if " shade " in c]
    previews = [c for c in ran if " preview " in c]
    # The three toons painted with that ramp, and the previews that show them.
    assert len(shades) == 3 and all("--ramp build/ramp-sunset.png" in c for c in shades), ran
    assert len(previews) == 3 and all(".sunset.png" in c for c in previews), ran
    assert len(ran) == 6
    after = snapshot(b)
    changed = sorted(k for k in after if after[k] != before.get(k))
    assert all(("sunset" in k) or ("preview" in k) or ("contact" in k) for k in changed), changed
    assert {f"{s}.sunset.png" for s in ("bricks", "part", "rock")} <= set(changed)


def test_depfiles_name_the_ramps(built):
    d = (built / "build" / "rock.sunset.d").read_text()
    assert d.splitlines()[0] == "build/rock.sunset.png: \\"
    assert "build/rock.normals.png" in d and "build/ramp-sunset.png" in d


def test_a_broken_mesh_fails_and_leaves_no_target(tmp_path):
    folder = copy_samples(tmp_path)
    make(folder, "meshes")
    part = folder / "build" / "part.obj"
    part.write_text("v 0 0 0\nthis is not a mesh\n")
    # The bakes are where a broken mesh fails; the rest of the set only adds
    # time (the whole set, serially, was 88 s of this suite).
    r = make(folder, "-k", "-j2", "bakes", check=False)
    assert r.returncode != 0
    assert "toonbake: error: build/part.obj" in r.stderr
    b = folder / "build"
    assert not list(b.glob("part.normals.*")) and not (b / "part.low.obj").exists()
    assert (b / "rock.normals.exr").is_file()  # -k: the other samples still built
    assert make(folder, "-q", "bakes", check=False).returncode != 0  # nothing failed looks fresh
    assert not [p for p in b.rglob(".*") if p.is_file()]


def test_two_clean_builds_are_byte_identical(built, tmp_path):
    other = copy_samples(tmp_path, "b")
    make(other, "-j2")
    a_files = sorted(p.relative_to(built / "build") for p in (built / "build").rglob("*") if p.is_file())
    b_files = sorted(p.relative_to(other / "build") for p in (other / "build").rglob("*") if p.is_file())
    assert a_files == b_files
    assert_same_outputs(built / "build", other / "build", a_files)
