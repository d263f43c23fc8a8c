"""Mutated mesh and image files through the real CLI (issue 13, hardened parsers).

Each case (tests/fuzz_inputs.py: a valid seed file, one deterministic
mutation) must end within seconds with exit 0 and its outputs when the
mutation left a usable file, or exit 1 or 2 with exactly one line
``toonbake: error: ...`` naming the file, no traceback, no "internal error"
and no file (not even a hidden temporary) in the output folder. stderr is
caught at the file-descriptor level (capfd), so lines native libraries print
themselves count too.

TOTAL cases of every kind and mutation (one for the SECONDARY commands):
about 720 cases (85 of them FBX and COLLADA), ~4 s, so all of them run by default.
"""

from __future__ import annotations

import time
import warnings

import fuzz_inputs as fz
import pytest
from conftest import files_in

from toonbake import procedural
from toonbake.meshio import write_obj

TOTAL = 12
#: Seconds a case may take (the slowest seen is ~1 s, a bake whose mutated
#: indices made a large, degenerate mesh).
LIMIT = 10.0

MESH_KINDS = ["obj", "ply_ascii", "ply_binary", "stl_ascii", "stl_binary", "glb", "fbx", "dae"]
IMAGE_KINDS = ["png16", "png8", "exr"]

#: (kind, command): the commands each kind of file is fed to.
TARGETS = (
    [(kind, "bake") for kind in MESH_KINDS]
    + [("obj", "bake-low"), ("obj", "export"), ("fbx", "bake-low"), ("dae", "bake-low")]
    + [(kind, "shade") for kind in IMAGE_KINDS]
    + [("png16", "preview"), ("exr", "shade-exr")]
)
#: Commands that see only a few mutations of their kind (cheap coverage of
#: another reader path, not a second full sweep).
SECONDARY = {"bake-low", "export", "preview", "shade-exr"}
#: Cases per mutation where not TOTAL: the assimp formats have more
#: mutations each (17 in all), and ~85 cases cover them in about a second.
COUNT = {"fbx": 5, "dae": 5}
#: Known failures outside the mesh readers, by case id (strict: a fix shows).
#: Cases known to fail, each with why (strict: a fixed one must leave).
KNOWN: dict[str, str] = {}


def _cases():
    for kind, command in TARGETS:
        for mutation in sorted(fz.MUTATIONS[kind]):
            count = 1 if command in SECONDARY else COUNT.get(kind, TOTAL)
            for index in range(count):
                name = f"{command}-{kind}-{mutation}-{index}"
                marks = [pytest.mark.xfail(strict=True, reason=KNOWN[name])] if name in KNOWN else []
                yield pytest.param(kind, command, mutation, index, id=name, marks=marks)


CASES = list(_cases())


@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz")
    write_obj(root / "quad.obj", procedural.quad())
    write_obj(root / "high.obj", fz.seed_mesh())
    (root / "texture.png").write_bytes(fz.image_bytes(".png", "uint8"))
    (root / "normals.png").write_bytes(fz.image_bytes(".png", "uint16"))
    return root, fz.seeds()


def command_line(command: str, path, corpus_root, out):
    bake = ["--size", 8, "--padding", 1, "--max-distance", 0.2, "--allow-misses", "--out-dir", out, "-q"]
    return {
        "bake": ["bake", path, "--low", corpus_root / "quad.obj", *bake],
        "bake-low": ["bake", corpus_root / "high.obj", "--low", path, *bake],
        "export": ["export", path, "--texture", corpus_root / "texture.png", "-o", out / "x.glb", "-q"],
        "shade": ["shade", path, "-o", out / "x.png", "-q"],
        "shade-exr": ["shade", path, "-o", out / "x.exr", "--ramp", "cool-warm", "-q"],
        "preview": [
            "preview",
            corpus_root / "quad.obj",
            "--normal-map",
            path,
            "--size",
            "16x16",
            "-o",
            out / "x.png",
            "-q",
        ],
    }[command]


def run_fd(capfd, args):
    """``toonbake ARGS`` in-process; (exit code, stdout, stderr) as the
    process's file descriptors saw them. Python warnings, which pytest would
    otherwise swallow, are added to stderr as the console script prints them."""
    from toonbake_cli.main import main

    capfd.readouterr()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("default")
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
    out, err = capfd.readouterr()
    err += "".join(f"{w.category.__name__}: {w.message}\n" for w in caught)
    return code, out, err


def check(capfd, args, path, out):
    out.mkdir()
    start = time.perf_counter()
    code, stdout, stderr = run_fd(capfd, args)
    elapsed = time.perf_counter() - start
    assert elapsed < LIMIT, f"took {elapsed:.1f} s"
    assert stdout == ""
    if code == 0:
        assert stderr == ""  # -q: not a warning, not a native library's line
        assert files_in(out), "exit 0 without outputs"
        return code, stderr
    lines = stderr.splitlines()
    assert code in (1, 2) and len(lines) == 1, stderr
    assert lines[0].startswith("toonbake: error: ") and str(path) in lines[0], stderr
    assert "Traceback" not in stderr and "internal error" not in stderr, stderr
    assert "No module named" not in stderr, stderr  # trimesh's optional decoder, not the file's fault
    assert files_in(out) == [], "a failed command left files behind"
    return code, stderr


@pytest.mark.parametrize("kind", fz.KINDS)
def test_seed_files_are_valid(corpus, capfd, tmp_path, kind):
    # The mutations start from files every target command accepts.
    root, seeds = corpus
    path = tmp_path / ("seed" + fz.EXTENSIONS[kind])
    path.write_bytes(seeds[kind])
    for command in {c for k, c in TARGETS if k == kind}:
        out = tmp_path / command
        code, stderr = check(capfd, command_line(command, path, root, out), path, out)
        assert code == 0, stderr


def test_mutations_are_deterministic_and_change_the_file(corpus):
    _, seeds = corpus
    for kind in fz.KINDS:
        for mutation in fz.MUTATIONS[kind]:
            a = [fz.mutate(seeds[kind], kind, mutation, i) for i in range(3)]
            assert a == [fz.mutate(seeds[kind], kind, mutation, i) for i in range(3)]
            assert any(x != seeds[kind] for x in a), (kind, mutation)


@pytest.mark.parametrize("kind, command, mutation, index", CASES)
def test_mutated_input(corpus, capfd, tmp_path, kind, command, mutation, index):
    root, seeds = corpus
    path = tmp_path / ("in" + fz.EXTENSIONS[kind])
    path.write_bytes(fz.mutate(seeds[kind], kind, mutation, index))
    out = tmp_path / "out"
    check(capfd, command_line(command, path, root, out), path, out)
