"""Blender's answers for toonbake's tangent checks, through the ``bpy`` module.

Runs under a Python that has ``bpy`` (``pip install bpy`` gives Blender 5.0.1
for Python 3.11; it pins numpy 1.26, so use a separate virtual environment
from toonbake's)::

    python bench/blender_reference.py tangents MESH.obj OUT.npz
    python bench/blender_reference.py bake HIGH.obj LOW.obj OUT.exr --size N \
        [--space TANGENT|OBJECT] [--extrusion D] [--max-ray-distance D] [--margin N]

``tangents``: imports the OBJ (toonbake's writer: one ``v``/``vt``/``vn`` index
per corner), runs Blender's MikkTSpace (``Mesh.calc_tangents``) and saves
per-corner ``tangent`` (F, 3, 3), ``sign`` (F, 3), and the corner positions,
normals and UVs Blender saw (to check the corner correspondence).

``bake``: Cycles "selected to active" normal bake of HIGH onto LOW's UVs
(one sample per texel, ``--extrusion`` cage distance, smooth shading on both
meshes, the imported custom normals kept), saved as float EXR.

toonbake does not import this file; bench/bench_maps.py and the tests read
what it writes.
"""

from __future__ import annotations

import argparse
import sys

import bpy
import numpy as np


def reset() -> None:
    bpy.ops.wm.read_factory_settings(use_empty=True)


def file_normals(path: str) -> np.ndarray | None:
    """The ``vn`` rows of a toonbake OBJ (one per ``v``, same order)."""
    rows = []
    with open(path, encoding="ascii") as fh:
        for line in fh:
            if line.startswith("vn "):
                rows.append([float(x) for x in line.split()[1:4]])
    return np.array(rows, dtype=np.float64) if rows else None


def import_obj(path: str):
    before = set(bpy.data.objects)
    bpy.ops.wm.obj_import(filepath=path, forward_axis="Y", up_axis="Z")
    (obj,) = [o for o in bpy.data.objects if o not in before]
    mesh = obj.data
    # Blender marks imported faces sharp unless the file says "s 1" (its
    # tangent bake then takes the face normal, not the file's), and stores
    # the file's normals as int16 pairs in each corner's normal space: with
    # every face sharp, corners of one vertex decode to normals differing by
    # up to 1e-4, which splits MikkTSpace's vertices (tangents then differ by
    # up to 36 degrees on a 600-face mesh). Smooth the faces and store the
    # file's normals as Blender 5's free (float) custom normals instead.
    mesh.shade_smooth()
    normals = file_normals(path)
    if normals is not None:
        if len(normals) != len(mesh.vertices):
            sys.exit(f"{path}: expected one vn per v (toonbake's OBJ writer)")
        corner_vert = np.zeros(len(mesh.loops), np.int32)
        mesh.loops.foreach_get("vertex_index", corner_vert)
        mesh.attributes.remove(mesh.attributes["custom_normal"])
        attribute = mesh.attributes.new("custom_normal", "FLOAT_VECTOR", "CORNER")
        attribute.data.foreach_set("vector", normals[corner_vert].astype(np.float32).ravel())
        mesh.update()
    return obj


def corner_arrays(mesh):
    n_loops = len(mesh.loops)
    tangent = np.zeros(n_loops * 3, np.float32)
    sign = np.zeros(n_loops, np.float32)
    normal = np.zeros(n_loops * 3, np.float32)
    mesh.loops.foreach_get("tangent", tangent)
    mesh.loops.foreach_get("bitangent_sign", sign)
    mesh.loops.foreach_get("normal", normal)
    vert = np.zeros(n_loops, np.int32)
    mesh.loops.foreach_get("vertex_index", vert)
    co = np.zeros(len(mesh.vertices) * 3, np.float32)
    mesh.vertices.foreach_get("co", co)
    uv = np.zeros(n_loops * 2, np.float32)
    mesh.uv_layers.active.data.foreach_get("uv", uv)
    return tangent.reshape(-1, 3), sign, normal.reshape(-1, 3), co.reshape(-1, 3)[vert], uv.reshape(-1, 2)


def tangents(args) -> None:
    reset()
    obj = import_obj(args.mesh)
    mesh = obj.data
    if any(len(p.vertices) != 3 for p in mesh.polygons):
        sys.exit("tangents: the mesh must be all triangles")
    mesh.calc_tangents()
    tangent, sign, normal, position, uv = corner_arrays(mesh)
    np.savez(
        args.out,
        tangent=tangent.reshape(-1, 3, 3),
        sign=sign.reshape(-1, 3),
        normal=normal.reshape(-1, 3, 3),
        position=position.reshape(-1, 3, 3),
        uv=uv.reshape(-1, 3, 2),
        blender=np.array(bpy.app.version_string),
    )


def bake(args) -> None:
    reset()
    import addon_utils

    addon_utils.enable("cycles", default_set=True)
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 1
    scene.cycles.use_denoising = False
    high = import_obj(args.high)
    low = import_obj(args.low)
    image = bpy.data.images.new("bake", args.size, args.size, alpha=True, float_buffer=True)
    image.colorspace_settings.name = "Non-Color"
    material = bpy.data.materials.new("bake")
    material.use_nodes = True
    node = material.node_tree.nodes.new("ShaderNodeTexImage")
    node.image = image
    material.node_tree.nodes.active = node
    low.data.materials.clear()
    low.data.materials.append(material)
    bpy.ops.object.select_all(action="DESELECT")
    high.select_set(True)
    low.select_set(True)
    bpy.context.view_layer.objects.active = low
    bpy.ops.object.bake(
        type="NORMAL",
        normal_space=args.space,
        use_selected_to_active=True,
        cage_extrusion=args.extrusion,
        max_ray_distance=args.max_ray_distance,
        margin=args.margin,
        use_clear=True,
    )
    image.filepath_raw = args.out
    image.file_format = "OPEN_EXR"
    image.save()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    t = sub.add_parser("tangents")
    t.add_argument("mesh")
    t.add_argument("out")
    b = sub.add_parser("bake")
    b.add_argument("high")
    b.add_argument("low")
    b.add_argument("out")
    b.add_argument("--size", type=int, default=256)
    b.add_argument("--space", choices=["TANGENT", "OBJECT"], default="TANGENT")
    b.add_argument("--extrusion", type=float, default=0.05)
    b.add_argument("--max-ray-distance", type=float, default=0.0)
    b.add_argument("--margin", type=int, default=0)
    args = parser.parse_args()
    {"tangents": tangents, "bake": bake}[args.command](args)


if __name__ == "__main__":
    main()
