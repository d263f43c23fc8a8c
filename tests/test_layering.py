"""Style rules that can be checked: one-way imports, one backend per module."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BACKENDS = {"embreex": "rays.py", "xatlas": "unwrap.py", "OpenImageIO": "imageio.py", "trimesh": "meshio.py", "assimp_py": "meshio.py", "plyfile": "meshio.py", "fast_simplification": "simplify.py", "click": None}


def imports(path):
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            yield from (a.name.split(".")[0] for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            yield node.module.split(".")[0]


def test_library_never_imports_the_cli_and_each_backend_lives_in_one_module():
    for path in sorted((ROOT / "toonbake").glob("*.py")):
        names = set(imports(path))
        assert "toonbake_cli" not in names and "cli" not in names, path
        for backend, home in BACKENDS.items():
            if backend in names:
                assert path.name == home, f"{path.name} imports {backend}"


def test_cli_imports_backends_only_through_the_library():
    for path in sorted((ROOT / "cli").glob("*.py")):
        names = set(imports(path))
        for backend in BACKENDS:
            if backend != "click":
                assert backend not in names, f"{path.name} imports {backend}"


def test_the_ruff_configuration_parses():
    """pyproject's [tool.ruff] is valid for the ruff the test extra pins (the
    findings themselves are fixed in a commit of their own, not here)."""
    import shutil
    import subprocess

    import pytest

    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed (pip install '.[test]')")
    r = subprocess.run([ruff, "check", "--exit-zero", "--statistics", "toonbake/__init__.py"], cwd=ROOT, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
