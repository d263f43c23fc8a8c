"""Style rules that can be checked: one-way imports, one backend per module."""

import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BACKENDS = {
    "embreex": "rays.py",
    "xatlas": "unwrap.py",
    "OpenImageIO": "imageio.py",
    "trimesh": "meshio.py",
    "assimp_py": "meshio.py",
    "plyfile": "meshio.py",
    "fast_simplification": "simplify.py",
    "numba": "jit.py",
    "isal": "deflate.py",
    "click": None,
}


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


def test_the_code_is_ruff_clean_and_formatted():
    """pyproject's [tool.ruff]: ``ruff check`` finds nothing and ``ruff
    format`` would change nothing (applied once, in a commit of its own)."""
    import shutil
    import subprocess

    import pytest

    ruff = shutil.which("ruff")
    if ruff is None:
        pytest.skip("ruff is not installed (pip install '.[test]')")
    for args in (["check", "--quiet", "."], ["format", "--check", "--quiet", "."]):
        r = subprocess.run([ruff, *args], cwd=ROOT, capture_output=True, text=True)
        assert r.returncode == 0, f"ruff {' '.join(args)}:\n{r.stdout}{r.stderr}"


# The house (toonbake/__init__.py's module notes): stage modules, each what
# one command does, over foundation modules that several stages share. A
# stage imports foundations and its own parts, never another stage; a
# foundation imports only foundations. A new module goes in one of these.
FOUNDATIONS = {
    "conventions",
    "errors",  # written once: image rows, UVs, encodings; the error types
    "geometry",
    "camera",
    "rays",
    "raster",
    "tangent",  # mesh arrays, views and traces, Embree, UV rasters, MikkTSpace
    "jit",
    "kernels",
    "forks",
    "dilate",  # numba and the compiled loops; gutter padding (bake and the glTF export pad)
    "imageio",
    "pngfile",
    "exrfile",
    "deflate",
    "textures",
    "animation",
    "outputs",  # images, the maps laid over a normal map, sheets/APNG/GIF, output sets
    "meshio",
    "fastload",
    "objscan",
    "albedo",
    "gltf",
    "procedural",  # mesh files (the compiled OBJ scanner, fast PLY) with their colours (meshio reads .glb through gltf), test meshes
    "ramps",
    "toon",
    "outline",  # the paper's equations and toon controls, their ramps, screen-space lines
}
# Stage -> its modules. Parts of one stage import each other; that grouping
# is the allow-list, one reason per part.
STAGES = {
    "bake": {
        "bake",
        "maps",
        "ao",
        "curvature",  # the maps as plug-ins, and the two whose samples need rays or the high mesh's curvature
        "unwrap",
        "packing",
        "simplify",  # bake's "prepare the low mesh": decimate, then unwrap and pack (groups does both per object)
        "groups",
        "udim",  # --match names and UDIM tiles: bake() per group / per tile, and bake() asks them back
        "bakefiles",  # write_bake: the files of a BakeResult
    },
    "shade": {"shade"},
    "sweep": {"sweep"},
    "billboard": {"billboard"},
    "preview": {"preview"},
    "view": {"viewer", "live"},  # live: the GLSL program's inputs, which only the viewer's page runs
}
# The public facade (toonbake.bake(...), toonbake.shade(...), ...): it may
# import every stage, and nothing in the library imports it.
FACADE = {"__init__", "api"}


def library_imports(source: str, *, package: str = "toonbake") -> set[str]:
    """The toonbake modules ``source`` imports, at module level or inside a
    function (``from toonbake import x`` and ``from . import x`` count as
    importing module x; ``from toonbake.x import y`` as importing x; the
    package's own ``__version__`` is no module)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom):
            module = (node.module or "") if node.level == 0 else ".".join(filter(None, [package, node.module]))
            parts = module.split(".")
            if parts[0] != package:
                continue
            if len(parts) > 1:
                found.add(parts[1])
            else:
                found.update(a.name for a in node.names if not a.name.startswith("__"))
        elif isinstance(node, ast.Import):
            found.update(a.name.split(".")[1] for a in node.names if a.name.startswith(package + "."))
    return found


def test_library_imports_sees_every_form_of_import():
    source = (
        "import numpy\nimport toonbake.a\nfrom toonbake import b, c as d\nfrom toonbake.e import f\nfrom . import g\n"
        "from .h import i\nfrom toonbakery import j\nfrom toonbake import __version__\ndef later():\n    from toonbake.k import m\n    import toonbake.n.o\n"
    )
    assert library_imports(source) == {"a", "b", "c", "e", "g", "h", "k", "n"}


def test_stage_modules_import_no_other_stage_and_foundations_no_stage():
    modules = {p.stem: p for p in (ROOT / "toonbake").glob("*.py")}
    stage_of = {part: stage for stage, parts in STAGES.items() for part in parts}
    placed = [*FOUNDATIONS, *stage_of, *FACADE]
    assert len(placed) == len(set(placed)), "a module is placed twice"
    assert set(modules) == set(placed), (
        f"place {sorted(set(modules) - set(placed))} in tests/test_layering.py (gone: {sorted(set(placed) - set(modules))})"
    )
    for name, path in sorted(modules.items()):
        imported = library_imports(path.read_text()) - {name}
        assert name in FACADE or not imported & FACADE, f"{name} imports the facade {sorted(imported & FACADE)}"
        if name in FOUNDATIONS:
            assert imported <= FOUNDATIONS, (
                f"foundation {name} imports the stage module(s) {sorted(imported - FOUNDATIONS)}"
            )
        elif name in stage_of:
            own = STAGES[stage_of[name]]
            sideways = imported - FOUNDATIONS - own
            assert not sideways, f"{name} (stage {stage_of[name]}) imports {sorted(sideways)} of another stage"
