"""The README's "Python API" snippet runs as printed."""

import re
from pathlib import Path

import numpy as np

from toonbake import procedural
from toonbake.imageio import read_image
from toonbake.meshio import write_obj

README = Path(__file__).resolve().parents[1] / "README.md"


def python_api_snippet() -> str:
    section = README.read_text(encoding="utf-8").split("## Python API", 1)[1].split("\n## ", 1)[0]
    blocks = re.findall(r"```python\n(.*?)```", section, re.S)
    assert len(blocks) == 1, "the Python API section has one snippet"
    return blocks[0]


def test_the_snippet_is_six_lines():
    assert len([line for line in python_api_snippet().splitlines() if line.strip()]) == 6


def test_the_python_api_snippet_runs(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    write_obj("sculpt.obj", procedural.icosphere(3))  # 1280 faces: baked onto 500
    exec(compile(python_api_snippet(), str(README), "exec"), {})
    normals = read_image("sculpt.normals.png")
    toon = read_image("sculpt.toon.png")
    assert normals.pixels.shape == (256, 256, 4) and normals.bits == 16
    assert toon.pixels.shape == (256, 256, 4) and toon.bits == 8
    covered = normals.pixels[..., 3] > 0
    # A sphere's normals are unit vectors: the decoded covered texels are
    # within the 16-bit quantisation and the decimation's facets of length 1.
    lengths = np.linalg.norm(2 * normals.pixels[covered][:, :3] - 1, axis=1)
    assert covered.mean() > 0.5 and np.all(np.abs(lengths - 1) < 1e-3)
