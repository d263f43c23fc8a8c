"""Style rules that can be checked: one-way imports, one backend per module."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BACKENDS = {"embreex": "rays.py", "xatlas": "unwrap.py", "OpenImageIO": "imageio.py", "trimesh": "meshio.py", "assimp_py": "meshio.py", "plyfile": "meshio.py", "fast_simplification": "simplify.py", "numba": "jit.py", "click": None}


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


def cli_imports(path):
    """The toonbake_cli modules ``path`` imports (``from toonbake_cli import x``
    counts as importing module x)."""
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "toonbake_cli":
            parts = node.module.split(".")
            if len(parts) > 1:
                yield parts[1]
            else:
                yield from (a.name for a in node.names)
        elif isinstance(node, ast.Import):
            yield from (a.name.split(".")[1] for a in node.names if a.name.startswith("toonbake_cli."))


def test_cli_command_modules_do_not_import_each_other():
    commands = set(cli_imports(ROOT / "cli" / "main.py"))
    assert {"bake", "shade", "sweep", "preview", "view", "billboard", "export"} <= commands
    helpers = {p.stem for p in (ROOT / "cli").glob("*.py")} - commands - {"main", "__init__"}
    assert "options" in helpers
    for path in sorted((ROOT / "cli").glob("*.py")):
        if path.stem == "main":
            continue
        imported = set(cli_imports(path))
        assert not imported & commands, f"{path.name} imports the command module(s) {sorted(imported & commands)}"
        assert imported <= helpers, path.name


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
