"""Regenerate tests/data/blender_ico.fbx and blender_ico.obj: a binary FBX as
Blender writes it, and the same object's data as Blender holds it.

    /path/to/venv-with-bpy/bin/python bench/blender_fbx.py

Runs inside Blender's Python (bpy) only. The object is an ico sphere with
UVs, smooth normals and a hard-edged cap (so normals are split per corner),
placed with a translation, rotation and non-uniform scale. Blender's own
FBX exporter writes the FBX with its defaults: binary, Y up, -Z forward,
and its "FBX_SCALE_NONE" units: metres written as centimetres (every
object's transform times 100, UnitScaleFactor 1). The OBJ is written here,
one vertex per face corner, each value the shortest text of a float32:
positions and normals in world space (the object's matrix, normals by its
inverse transpose) turned to the FBX's Y-up axes (x, y, z) -> (x, z, -y),
positions in the FBX's centimetres, UVs as stored. So the test compares
what the FBX reader gives with what Blender had, not with a second
exporter's rounding.
"""

from __future__ import annotations

import math
import os

import bpy
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
OUT = os.path.join(HERE, "..", "tests", "data")


def main() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)
    bpy.ops.mesh.primitive_ico_sphere_add(subdivisions=2, radius=1.0)
    obj = bpy.context.active_object
    obj.name = "Gem"
    obj.location = (0.5, -1.0, 2.0)
    obj.rotation_euler = (math.radians(20), math.radians(30), math.radians(40))
    obj.scale = (1.5, 1.0, 0.75)
    mesh = obj.data
    mesh.shade_smooth()
    for edge in mesh.edges:  # a hard ring around the top cap: split normals
        z = [mesh.vertices[i].co.z for i in edge.vertices]
        edge.use_edge_sharp = all(0.5 < c < 0.9 for c in z)
    bpy.context.view_layer.update()
    os.makedirs(OUT, exist_ok=True)
    bpy.ops.export_scene.fbx(filepath=os.path.join(OUT, "blender_ico.fbx"), use_selection=True, object_types={"MESH"}, bake_anim=False, add_leaf_bones=False)

    world = np.array(obj.matrix_world, dtype=np.float64)
    normal_matrix = np.linalg.inv(world[:3, :3]).T
    to_y_up = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    loops = mesh.loops
    co = np.array([mesh.vertices[loop.vertex_index].co[:] for loop in loops], dtype=np.float32).astype(np.float64)
    cn = np.array([n.vector[:] for n in mesh.corner_normals], dtype=np.float32).astype(np.float64)
    uv = np.array([d.uv[:] for d in mesh.uv_layers.active.data], dtype=np.float32).astype(np.float64)
    positions = 100.0 * (co @ world[:3, :3].T + world[:3, 3]) @ to_y_up.T
    normals = cn @ normal_matrix.T
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)) @ to_y_up.T
    faces = [list(p.loop_indices) for p in mesh.polygons]
    lines = ["# Blender's data of blender_ico.fbx (bench/blender_fbx.py): world space, Y up, centimetres, one vertex per corner"]
    def rows(prefix, values):
        return [prefix + " " + " ".join(str(x) for x in row) for row in np.asarray(values, np.float32)]

    lines += rows("v", positions) + rows("vt", uv) + rows("vn", normals)
    lines += ["f " + " ".join(f"{i + 1}/{i + 1}/{i + 1}" for i in f) for f in faces]
    with open(os.path.join(OUT, "blender_ico.obj"), "w", encoding="ascii", newline="\n") as fh:
        fh.write("\n".join(lines) + "\n")


if __name__ == "__main__":
    main()
