"""toonbake's tangent-space (and object-space) bake beside Blender's, on the same pair.

    python bench/blender_compare.py --blender-python /path/to/venv-with-bpy/bin/python \
        [--subdivisions 6] [--faces 3000] [--size 512] [--json OUT]

A bumpy icosphere (its vertex normals written to the file, so both bakers
interpolate the same normals) is baked by ``toonbake bake --maps
normals,tangent``; Blender (bench/blender_reference.py ``bake``: Cycles,
selected to active, cage extrusion beyond the bumps) bakes the same high
mesh onto toonbake's own NAME.low.obj, in tangent and in object space.
Texels compared: those whose centre lies inside a low triangle at least one
texel from any chart border (where the two rasterisers place border samples
differently). Reported: angles between the decoded normals of the two maps
(degrees), and the same for the object-space maps, which separates
disagreement in the basis from disagreement in the hits.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, HERE)

from bench_bake import bumpy_sphere  # noqa: E402

from toonbake.conventions import uv_to_pixel  # noqa: E402
from toonbake.geometry import boundary_edges, vertex_normals  # noqa: E402
from toonbake.imageio import read_image  # noqa: E402
from toonbake.meshio import load_mesh, write_obj  # noqa: E402
from toonbake.raster import rasterize_centres  # noqa: E402


def angles(a, b):
    a = a / np.linalg.norm(a, axis=-1, keepdims=True)
    b = b / np.linalg.norm(b, axis=-1, keepdims=True)
    return np.degrees(np.arctan2(np.linalg.norm(np.cross(a, b), axis=-1), np.sum(a * b, axis=-1)))


def stats(err):
    return {
        k: round(float(v), 4)
        for k, v in (
            ("mean", err.mean()),
            ("median", np.median(err)),
            ("p95", np.percentile(err, 95)),
            ("p99", np.percentile(err, 99)),
            ("max", err.max()),
        )
    }


def interior_texels(low, size):
    """(H, W) bool: texel centres inside a triangle, one texel clear of chart borders."""
    from scipy import ndimage

    p = uv_to_pixel(low.uvs[low.faces], size, size)
    inside = rasterize_centres(p, size, size)
    border = np.zeros((size, size), bool)
    edges = boundary_edges(low.faces)
    for f, k in zip(*np.nonzero(edges)):
        a, b = p[f, k], p[f, (k + 1) % 3]
        steps = int(np.ceil(np.abs(b - a).max() * 2)) + 1
        pts = a[None, :] + np.linspace(0, 1, steps)[:, None] * (b - a)[None, :]
        c = np.clip(np.floor(pts).astype(int), 0, size - 1)
        border[c[:, 1], c[:, 0]] = True
    return inside & ~ndimage.binary_dilation(border, iterations=1), inside


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--blender-python", required=True)
    parser.add_argument("--subdivisions", type=int, default=6)
    parser.add_argument("--faces", type=int, default=3000)
    parser.add_argument("--size", type=int, default=512)
    parser.add_argument("--json")
    parser.add_argument("--keep", help="keep the files in this folder")
    args = parser.parse_args()
    tmp = args.keep or tempfile.mkdtemp()
    os.makedirs(tmp, exist_ok=True)
    high = bumpy_sphere(args.subdivisions)
    high = high.replace(normals=vertex_normals(high.vertices, high.faces))
    high_path = os.path.join(tmp, "bumpy.obj")
    write_obj(high_path, high)
    subprocess.run(
        [
            sys.executable,
            "-m",
            "toonbake_cli.main",
            "bake",
            high_path,
            "--faces",
            str(args.faces),
            "--size",
            str(args.size),
            "--maps",
            "normals,tangent",
            "--out-dir",
            tmp,
            "-q",
        ],  # fmt: skip
        check=True,
    )
    low_path = os.path.join(tmp, "bumpy.low.obj")
    low = load_mesh(low_path)
    ours_t = read_image(os.path.join(tmp, "bumpy.tangent.exr")).pixels[..., :3] * 2 - 1
    ours_o = read_image(os.path.join(tmp, "bumpy.normals.exr")).pixels[..., :3] * 2 - 1
    diagonal = float(np.linalg.norm(high.vertices.max(0) - high.vertices.min(0)))
    extrusion = 0.03 * diagonal  # beyond the bumps (2% of the radius) and the decimation error
    out = {}
    for space in ("TANGENT", "OBJECT"):
        exr = os.path.join(tmp, f"blender.{space.lower()}.exr")
        subprocess.run(
            [
                args.blender_python,
                os.path.join(HERE, "blender_reference.py"),
                "bake",
                high_path,
                low_path,
                exr,
                "--size",
                str(args.size),
                "--space",
                space,
                "--extrusion",
                str(extrusion),
                "--max-ray-distance",
                str(2 * extrusion),
            ],  # fmt: skip
            check=True,
            capture_output=True,
        )
        # Blender stores 0.5 n + 0.5 + 1e-5 (bake.cc, normal_compress).
        out[space] = read_image(exr).pixels[..., :3] - 1e-5
        out[space] = out[space] * 2 - 1
    interior, inside = interior_texels(low, args.size)
    report = {
        "blender": "5.0.1 (bpy)",
        "high_faces": int(len(high.faces)),
        "low_faces": int(len(low.faces)),
        "size": args.size,
        "texels_interior": int(interior.sum()),
        "texels_centre_inside": int(inside.sum()),
        "tangent_deg": stats(angles(ours_t[interior], out["TANGENT"][interior])),
        "object_deg": stats(angles(ours_o[interior], out["OBJECT"][interior])),
        "tangent_deg_all_centres": stats(angles(ours_t[inside], out["TANGENT"][inside])),
        # Blender's tangent map against its own object map, decoded in
        # toonbake's basis: how much of the difference is the basis.
        "tangent_vs_object_gap_deg": stats(
            np.abs(
                angles(ours_t[interior], out["TANGENT"][interior]) - angles(ours_o[interior], out["OBJECT"][interior])
            )
        ),
    }
    print(json.dumps(report, indent=2))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(report, fh, indent=2)


if __name__ == "__main__":
    main()
