"""Regenerate tests/data/blender_ico.fbx and blender_ico.obj: a binary FBX as
Blender writes it, and the same object's data as Blender holds it.

    /path/to/venv-with-bpy/bin/python bench/blender_fbx.py

Runs inside Blender's Python (bpy) only. Two objects: "Gem", an ico
sphere with UVs, smooth normals and a hard-edged cap (so normals are split
per corner), placed with a translation, rotation and non-uniform scale;
and "Base", a flat-shaded cube under it (its quads triangulated first, as
the reader does). Blender's own
FBX exporter writes the FBX with its defaults: binary, Y up, -Z forward,
and its "FBX_SCALE_NONE" units: metres written as centimetres (every
object's transform times 100, UnitScaleFactor 1). The OBJ is written here,
one vertex per face corner, one ``o`` per object (by name), each value the shortest text of a float32:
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
    gem = bpy.context.active_object
    gem.name = "Gem"
    gem.location = (0.5, -1.0, 2.0)
    gem.rotation_euler = (math.radians(20), math.radians(30), math.radians(40))
    gem.scale = (1.5, 1.0, 0.75)
    gem.data.shade_smooth()
    for edge in gem.data.edges:  # a hard ring around the top cap: split normals
        z = [gem.data.vertices[i].co.z for i in edge.vertices]
        edge.use_edge_sharp = all(0.5 < c < 0.9 for c in z)
    bpy.ops.mesh.primitive_cube_add(size=1.0, location=(0.5, -1.0, 0.6))
    base = bpy.context.active_object
    base.name = "Base"
    base.scale = (2.0, 2.0, 0.2)
    bpy.ops.object.mode_set(mode="EDIT")
    bpy.ops.mesh.select_all(action="SELECT")
    bpy.ops.mesh.quads_convert_to_tris()
    bpy.ops.object.mode_set(mode="OBJECT")
    bpy.ops.object.select_all(action="SELECT")
    bpy.context.view_layer.update()
    os.makedirs(OUT, exist_ok=True)
    bpy.ops.export_scene.fbx(
        filepath=os.path.join(OUT, "blender_ico.fbx"),
        use_selection=True,
        object_types={"MESH"},
        bake_anim=False,
        add_leaf_bones=False,
    )

    lines = [
        "# Blender's data of blender_ico.fbx (bench/blender_fbx.py): world space, Y up, centimetres, one vertex per corner"
    ]
    faces, start = [], 0
    for obj in sorted(bpy.context.scene.objects, key=lambda o: o.name):
        rows, corner_faces = corners(obj)
        lines += rows
        faces.append("o " + obj.name)
        faces += ["f " + " ".join(f"{start + i + 1}/{start + i + 1}/{start + i + 1}" for i in f) for f in corner_faces]
        start += sum(len(f) for f in corner_faces)
    with open(os.path.join(OUT, "blender_ico.obj"), "w", encoding="ascii", newline="\n") as fh:
        fh.write("\n".join(lines + faces) + "\n")


def corners(obj):
    """(v, vt and vn lines, each face's corner numbers) of ``obj``, one
    vertex per corner (see the module notes)."""
    mesh = obj.data
    world = np.array(obj.matrix_world, dtype=np.float64)
    normal_matrix = np.linalg.inv(world[:3, :3]).T
    to_y_up = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])
    co = np.array([mesh.vertices[loop.vertex_index].co[:] for loop in mesh.loops], dtype=np.float32).astype(np.float64)
    cn = np.array([n.vector[:] for n in mesh.corner_normals], dtype=np.float32).astype(np.float64)
    uv = np.array([d.uv[:] for d in mesh.uv_layers.active.data], dtype=np.float32).astype(np.float64)
    positions = 100.0 * (co @ world[:3, :3].T + world[:3, 3]) @ to_y_up.T
    normals = cn @ normal_matrix.T
    normals = (normals / np.linalg.norm(normals, axis=1, keepdims=True)) @ to_y_up.T

    def rows(prefix, values):
        return [prefix + " " + " ".join(str(x) for x in row) for row in np.asarray(values, np.float32)]

    return rows("v", positions) + rows("vt", uv) + rows("vn", normals), [list(p.loop_indices) for p in mesh.polygons]


if __name__ == "__main__":
    main()
