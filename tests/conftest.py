"""Shared fixtures: generated meshes, the shared real meshes, a CLI runner."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest

from toonbake.meshio import write_obj
from toonbake import procedural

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


def files_in(folder) -> list[str]:
    """Every file under folder (hidden temporaries included), relative."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*") if p.is_file())


def angle_deg(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arccos(np.clip(np.sum(a * b, axis=-1), -1.0, 1.0)))
