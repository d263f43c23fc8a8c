"""Regenerate tests/data/blender_tangents.npz: Blender's MikkTSpace tangents
of the meshes in tests/tangent_meshes.py.

    python bench/blender_goldens.py --blender-python /path/to/venv-with-bpy/bin/python

Writes each mesh as toonbake's OBJ, has Blender (bench/blender_reference.py
``tangents``) compute its tangents, checks that Blender saw the same corners,
and stores mesh and answer side by side, so the test needs neither Blender
nor the generators to stay bit-stable.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))

from tangent_meshes import MESHES, unwrapped_sphere  # noqa: E402

from toonbake.meshio import load_mesh, write_obj  # noqa: E402


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blender-python", required=True, help="a Python with bpy (Blender as a module)")
    parser.add_argument("--out", default=os.path.join(HERE, "..", "tests", "data", "blender_tangents.npz"))
    args = parser.parse_args()
    arrays = {}
    meshes = dict(MESHES, unwrapped_sphere=unwrapped_sphere)
    with tempfile.TemporaryDirectory() as tmp:
        for name, make in meshes.items():
            obj = os.path.join(tmp, f"{name}.obj")
            write_obj(obj, make())
            mesh = load_mesh(obj)  # exactly what the file holds
            answer = os.path.join(tmp, f"{name}.npz")
            subprocess.run(
                [args.blender_python, os.path.join(HERE, "blender_reference.py"), "tangents", obj, answer],
                check=True,
                capture_output=True,
            )
            b = np.load(answer)
            assert np.abs(b["position"] - mesh.vertices[mesh.faces]).max() < 1e-6, name
            assert np.abs(b["uv"] - mesh.uvs[mesh.faces]).max() < 1e-6, name
            for key, value in (
                ("vertices", mesh.vertices),
                ("faces", mesh.faces),
                ("normals", mesh.normals),
                ("uvs", mesh.uvs),
            ):
                arrays[f"{name}/{key}"] = value
            arrays[f"{name}/tangent"] = b["tangent"]
            arrays[f"{name}/sign"] = b["sign"]
            version = str(b["blender"])
    arrays["blender"] = np.array(version)
    os.makedirs(os.path.dirname(args.out), exist_ok=True)
    np.savez_compressed(args.out, **arrays)
    print(f"wrote {args.out} (Blender {version}, {len(meshes)} meshes)")


if __name__ == "__main__":
    main()
