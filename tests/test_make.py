"""One small Make build in the default run (the sample set's is slow):
a 64^2 bake and a shade through the toonbake command, incremental through
the depfiles the commands write."""

import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

from toonbake import procedural
from toonbake.imageio import write_image
from toonbake.meshio import write_obj

pytestmark = pytest.mark.skipif(shutil.which("make") is None, reason="GNU make is not installed")

# The ramp is deliberately not a prerequisite of its rule: only the shade's
# depfile names it, so a rebuild after touching it proves the depfile works.
# The low mesh has UVs (--low), so the bake neither decimates nor unwraps.
MAKEFILE = """\
TOONBAKE ?= toonbake
all: build/ball.toon.png
build/ball.normals.png:
\t$(TOONBAKE) bake relief.obj --low quad.obj --size 64 --out-dir build --name ball --depfile build/ball.bake.d -q
build/ball.toon.png: build/ball.normals.png
\t$(TOONBAKE) shade build/ball.normals.png --ramp ramp.png -o $@ --depfile build/ball.toon.d -q
-include build/ball.bake.d build/ball.toon.d
"""


def make(folder, *args):
    tool = f"{sys.executable} -m toonbake_cli.main"
    r = subprocess.run(
        ["make", "-C", str(folder), f"TOONBAKE={tool}", *args], capture_output=True, text=True, timeout=120
    )
    assert r.returncode == 0, f"make failed:\n{r.stdout}\n{r.stderr}"
    return [line for line in r.stdout.splitlines() if "toonbake_cli.main" in line]


def age(folder, seconds=100):
    """Make every file in ``folder`` older by ``seconds``, keeping their order
    (so the inputs look newer without a clock in the future)."""
    for path in folder.iterdir():
        t = path.stat().st_mtime - seconds
        os.utime(path, (t, t))


def test_a_small_build_is_incremental(tmp_path):
    relief = procedural.heightfield(
        lambda x, y: 0.05 * np.sin(6 * x) * np.sin(6 * y),
        lambda x, y: (0.3 * np.cos(6 * x) * np.sin(6 * y), 0.3 * np.sin(6 * x) * np.cos(6 * y)),
        16,
    )
    write_obj(tmp_path / "relief.obj", relief)
    write_obj(tmp_path / "quad.obj", procedural.quad())
    write_image(tmp_path / "ramp.png", np.float32([[[0.2, 0.1, 0.3], [0.5, 0.4, 0.3], [0.9, 0.8, 0.6]]]), dtype="uint8")
    (tmp_path / "Makefile").write_text(MAKEFILE)
    assert [c.split()[3] for c in make(tmp_path)] == ["bake", "shade"]
    toon = tmp_path / "build" / "ball.toon.png"
    assert toon.is_file() and (tmp_path / "build" / "ball.normals.exr").is_file()
    assert make(tmp_path) == []  # a second make does nothing
    age(tmp_path / "build")
    os.utime(tmp_path / "quad.obj", (0, 0))  # the bake's inputs stay older than its outputs
    os.utime(tmp_path / "relief.obj", (0, 0))
    assert [c.split()[3] for c in make(tmp_path)] == ["shade"]  # the shade's depfile names the ramp
    assert make(tmp_path) == []
    bake_deps = (tmp_path / "build" / "ball.bake.d").read_text()
    assert bake_deps.startswith("build/ball.normals.exr") and "relief.obj" in bake_deps and "quad.obj" in bake_deps
