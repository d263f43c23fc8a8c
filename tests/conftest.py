"""Shared fixtures: generated meshes, the shared real meshes, a CLI runner."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from toonbake import procedural
from toonbake.meshio import write_obj

#: ../shared/meshes beside the checkout, as CI has it (a user's clone may not).
SHARED_MESHES = Path(__file__).resolve().parents[1].parent / "shared" / "meshes"


def shared_mesh(name: str) -> Path:
    path = SHARED_MESHES / name
    if not path.is_file():
        pytest.skip(f"{path} not found: the shared test meshes live in ../shared/meshes beside the checkout")
    return path


# A smooth relief: two sine waves, amplitude 0.04 on a unit quad.
def relief_height(x, y):
    return 0.04 * np.sin(2 * np.pi * 2 * x) * np.cos(2 * np.pi * 1.5 * y)


def relief_gradient(x, y):
    hx = 0.04 * 2 * np.pi * 2 * np.cos(2 * np.pi * 2 * x) * np.cos(2 * np.pi * 1.5 * y)
    hy = -0.04 * 2 * np.pi * 1.5 * np.sin(2 * np.pi * 2 * x) * np.sin(2 * np.pi * 1.5 * y)
    return hx, hy


RELIEF_CELLS = 96


@pytest.fixture(scope="session")
def relief():
    return procedural.heightfield(relief_height, relief_gradient, RELIEF_CELLS)


@pytest.fixture(scope="session")
def mesh_dir(tmp_path_factory, relief):
    """OBJ files the CLI tests bake: a relief + its quad, a sphere, a bumpy sphere."""
    d = tmp_path_factory.mktemp("meshes")
    write_obj(d / "relief.obj", relief)
    write_obj(d / "quad.obj", procedural.quad())
    write_obj(d / "sphere.obj", procedural.icosphere(4))
    return d


class CliResult:
    def __init__(self, code, out, err):
        self.code, self.out, self.err = code, out, err

    def __repr__(self):
        return f"CliResult(code={self.code}, err={self.err!r})"


@pytest.fixture
def run(capsys):
    """Run ``toonbake ARGS`` in-process through the real entry point."""
    from toonbake_cli.main import main

    def _run(*args):
        capsys.readouterr()
        try:
            main([str(a) for a in args])
            code = 0
        except SystemExit as exc:
            code = exc.code if isinstance(exc.code, int) else 1
        captured = capsys.readouterr()
        return CliResult(code, captured.out, captured.err)

    return _run


def cli(*args):
    """Run toonbake outside the per-test capture (for module fixtures);
    fail the test unless it succeeds."""
    from toonbake_cli.main import main

    try:
        main([str(a) for a in args])
    except SystemExit as exc:
        assert exc.code in (0, None), f"toonbake {' '.join(map(str, args))} failed"


def assert_same_outputs(a, b, names):
    """The files ``names`` in folders a and b are byte-identical; a bake
    report may differ in its timings (``seconds``) only."""
    import json

    for name in names:
        x, y = Path(a) / name, Path(b) / name
        if str(name).endswith(".bake.json"):
            jx, jy = json.loads(x.read_text()), json.loads(y.read_text())
            jx.pop("seconds"), jy.pop("seconds")
            assert jx == jy, name
        else:
            assert x.read_bytes() == y.read_bytes(), name


def grid_interpolate(values: np.ndarray, uv: np.ndarray, cells: int = RELIEF_CELLS) -> np.ndarray:
    """Per-vertex ``values`` (V, C) of a procedural.heightfield grid,
    linearly interpolated in its triangles under each (u, v): computed from
    the grid's own structure, independent of the rasteriser and Embree."""
    g = cells
    x, y = uv[:, 0] * g, uv[:, 1] * g
    i = np.clip(np.floor(x).astype(int), 0, g - 1)
    j = np.clip(np.floor(y).astype(int), 0, g - 1)
    fx, fy = x - i, y - j
    a = j * (g + 1) + i
    b, c, d = a + 1, a + g + 2, a + g + 1
    lower = (fx >= fy)[:, None]
    first = (1 - fx)[:, None] * values[a] + (fx - fy)[:, None] * values[b] + fy[:, None] * values[c]
    second = (1 - fy)[:, None] * values[a] + fx[:, None] * values[c] + (fy - fx)[:, None] * values[d]
    return np.where(lower, first, second)


def files_in(folder) -> list[str]:
    """Every file under folder (hidden temporaries included), relative."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*") if p.is_file())


def angle_deg(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))


@pytest.fixture(scope="session")
def browser():
    """Headless Chromium with WebGL2 (tests/browser.py), or a skip saying why."""
    import browser as real

    why = real.available()
    if why:
        pytest.skip(why)
    p, b = real.launch()
    yield b
    b.close()
    p.stop()
