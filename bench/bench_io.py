"""Benchmark of mesh loading and map writing, as ratios against a floor
measured in the same run.

    python bench/bench_io.py [--quick] [--only load|write] [--repeat N]

Loading: ``load_mesh`` on large OBJ and PLY files (the bumpy spheres of
bench_bake.py at 328k and 1.3M faces: as ``write_obj`` writes them, 17-digit
numbers, and Blender-style, ``%.6f`` numbers with separate v/vt/vn indices),
fast path against the trimesh path it falls back to, in this process
(imports done) and in a fresh process (imports counted). Floor: reading the
file's bytes (``np.fromfile``).

Writing: one baked-like normal map (RGBA float32, smooth normals of a bumpy
sphere in chart-like islands, alpha = coverage) at 2048^2 and 4096^2: EXR
codecs (toonbake.exrfile at ISA-L levels 0-3 beside OpenImageIO's), PNG deflate
levels beside libpng (time and size), and the bake's EXR + PNG pair
written one after the other and in parallel (``write_images``). Floor: an
uncompressed EXR of the same pixels.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from bench_bake import bumpy_sphere  # noqa: E402

from toonbake import meshio  # noqa: E402
from toonbake.imageio import write_image, write_images  # noqa: E402


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def blender_style_obj(mesh, path):
    """v (%.6f), vn (%.4f), vt (spherical, split at a seam), f v/vt/vn with
    separate indices, an o and an mtllib line: what Blender writes."""
    v = mesh.vertices
    n = v / np.linalg.norm(v, axis=1)[:, None]
    f = mesh.faces
    c = v[f]
    u = (np.arctan2(c[..., 0], c[..., 2]) / (2 * np.pi)) % 1.0
    wrap = (u.max(1) - u.min(1)) > 0.5
    u[wrap] = np.where(u[wrap] < 0.5, u[wrap] + 1, u[wrap])
    w = np.arccos(np.clip(c[..., 1] / np.linalg.norm(c, axis=2), -1, 1)) / np.pi
    uv = np.round(np.stack([u, 1 - w], -1).reshape(-1, 2), 6)
    key, vt_idx = np.unique(uv, axis=0, return_inverse=True)
    rows = np.stack([f + 1, vt_idx.reshape(-1, 3) + 1, f + 1], -1).reshape(-1, 9)
    with open(path, "w") as fh:
        fh.write("# blender-style\nmtllib none.mtl\no Sphere\n")
        fh.write("".join("v %.6f %.6f %.6f\n" % tuple(r) for r in v.tolist()))  # noqa: UP031
        fh.write("".join("vn %.4f %.4f %.4f\n" % tuple(r) for r in n.tolist()))  # noqa: UP031
        fh.write("".join("vt %.6f %.6f\n" % tuple(r) for r in key.tolist()))  # noqa: UP031
        fh.write("s 0\n")  # noqa: UP031
        fh.write("".join("f %d/%d/%d %d/%d/%d %d/%d/%d\n" % tuple(r) for r in rows.tolist()))  # noqa: UP031


def trimesh_path(path):
    saved = meshio._load_fast
    meshio._load_fast = lambda *a: None
    try:
        return meshio.load_mesh(path)
    finally:
        meshio._load_fast = saved


COLD = """
import sys, time
t0 = time.perf_counter()
from toonbake import meshio
if sys.argv[2] == "trimesh":
    meshio._load_fast = lambda *a: None
meshio.load_mesh(sys.argv[1])
print(time.perf_counter() - t0)
"""


def cold(path, which, repeat):
    runs = [
        float(
            subprocess.run([sys.executable, "-c", COLD, path, which], check=True, capture_output=True, text=True).stdout
        )
        for _ in range(repeat)
    ]
    return min(runs)


def bench_load(tmp, subdivisions, repeat):
    rows = []
    for sub in subdivisions:
        mesh = bumpy_sphere(sub)
        files = {}
        files[f"s{sub} write_obj"] = os.path.join(tmp, f"s{sub}.obj")
        meshio.write_obj(files[f"s{sub} write_obj"], mesh)
        files[f"s{sub} blender-style"] = os.path.join(tmp, f"s{sub}_b.obj")
        blender_style_obj(mesh, files[f"s{sub} blender-style"])
        import trimesh

        files[f"s{sub} binary ply"] = os.path.join(tmp, f"s{sub}.ply")
        trimesh.Trimesh(mesh.vertices, mesh.faces, process=False).export(files[f"s{sub} binary ply"])
        for name, path in files.items():
            fast = meshio.load_mesh(path)
            old = trimesh_path(path)
            same = all(
                (getattr(fast, k) is None and getattr(old, k) is None)
                or np.array_equal(getattr(fast, k), getattr(old, k))
                for k in ("vertices", "faces", "normals", "uvs", "face_group")
            )
            floor = best(lambda: np.fromfile(path, dtype=np.uint8), repeat)
            t_fast = best(lambda: meshio.load_mesh(path), repeat)
            t_old = best(lambda: trimesh_path(path), repeat)
            c_fast, c_old = cold(path, "fast", repeat), cold(path, "trimesh", repeat)
            rows.append((name, len(mesh.faces), os.path.getsize(path) / 1e6, floor, t_fast, t_old, c_fast, c_old, same))
            print(f"  {rows[-1]}", flush=True)
    print()
    print(
        f"{'file':20} {'faces':>8} {'MB':>6} {'floor':>6} {'fast':>6} {'trimesh':>7} {'speedup':>7} {'fast/floor':>10} | {'cold fast':>9} {'cold trimesh':>12} {'speedup':>7} same"
    )
    for name, faces, mb, floor, t_fast, t_old, c_fast, c_old, same in rows:
        print(
            f"{name:20} {faces:8d} {mb:6.1f} {floor:6.3f} {t_fast:6.3f} {t_old:7.3f} {t_old / t_fast:7.1f} {t_fast / floor:10.1f} | {c_fast:9.2f} {c_old:12.2f} {c_old / c_fast:7.1f} {same}"
        )
    print("floor: np.fromfile of the same bytes; cold: a fresh process, imports included (best of --repeat)")


def normal_map(size):
    """A baked-like object-space normal map: RGB = (N+1)/2 of a bumpy sphere
    over an equirectangular chart layout, alpha = coverage in islands."""
    j, i = np.mgrid[0:size, 0:size].astype(np.float32)
    u, v = (i + 0.5) / size, 1 - (j + 0.5) / size
    theta, phi = 2 * np.pi * u, np.pi * v
    n = np.stack([np.sin(phi) * np.sin(theta), np.cos(phi), np.sin(phi) * np.cos(theta)], -1)
    n += 0.15 * np.stack([np.sin(40 * u) * np.cos(31 * v), np.cos(23 * u + 7 * v), np.sin(37 * v)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    islands = (np.sin(9 * np.pi * u) * np.sin(7 * np.pi * v)) > -0.35
    rgba = np.concatenate([(n + 1) / 2, islands[..., None].astype(np.float32)], -1).astype(np.float32)
    return rgba


def _libpng_write(path, pixels):
    """The 16-bit PNG as OpenImageIO's libpng writer makes it (zlib level 1,
    the "up" filter): the writer toonbake.pngfile replaced, for comparison."""
    import OpenImageIO as oiio

    from toonbake.imageio import quantize

    height, width, channels = pixels.shape
    spec = oiio.ImageSpec(width, height, channels, oiio.UINT16)
    spec.attribute("png:filter", 32)
    spec.attribute("png:compressionLevel", 1)
    out = oiio.ImageOutput.create(path)
    out.open(path, spec)
    out.write_image(quantize(pixels, "uint16"))
    out.close()


def bench_write(tmp, sizes, repeat):
    for size in sizes:
        pixels = normal_map(size)
        exr, png = os.path.join(tmp, "m.exr"), os.path.join(tmp, "m.png")
        floor = best(lambda: write_image(exr, pixels, dtype="float", compression="none"), repeat)
        floor_size = os.path.getsize(exr)
        print(flush=True)
        print(f"{size}^2: floor (uncompressed float EXR) {floor:.3f} s, {floor_size / 1e6:.1f} MB")
        print(f"{'file':24} {'s':>6} {'/floor':>6} {'MB':>6} {'size':>5}")
        # toonbake's EXR writer (ZIP deflated by ISA-L on every core, the
        # default), at each level, beside OpenImageIO's codecs (OpenEXR).
        from toonbake import imageio

        default = imageio.EXR_LEVEL
        for level in (0, 1, 2, 3):
            imageio.EXR_LEVEL = level
            try:
                t = best(lambda: write_image(exr, pixels, dtype="float"), repeat)
            finally:
                imageio.EXR_LEVEL = default
            print(
                f"{'EXR float ISA-L ' + str(level):24} {t:6.3f} {t / floor:6.2f} {os.path.getsize(exr) / 1e6:6.1f} {os.path.getsize(exr) / floor_size:5.2f}",
                flush=True,
            )
        t = best(lambda: write_image(exr, pixels, dtype="half"), repeat)
        print(
            f"{'EXR half ISA-L ' + str(default):24} {t:6.3f} {t / floor:6.2f} {os.path.getsize(exr) / 1e6:6.1f} {os.path.getsize(exr) / floor_size:5.2f}",
            flush=True,
        )
        for codec in ("zip", "zips", "piz", "rle"):
            t = best(lambda: write_image(exr, pixels, dtype="float", compression=codec), repeat)
            print(
                f"{'EXR float ' + codec:24} {t:6.3f} {t / floor:6.2f} {os.path.getsize(exr) / 1e6:6.1f} {os.path.getsize(exr) / floor_size:5.2f}",
                flush=True,
            )
        for codec in ("zip", "piz", "dwaa"):
            t = best(lambda: write_image(exr, pixels, dtype="half", compression=codec), repeat)
            print(
                f"{'EXR half ' + codec + (' (lossy)' if codec == 'dwaa' else ''):24} {t:6.3f} {t / floor:6.2f} {os.path.getsize(exr) / 1e6:6.1f} {os.path.getsize(exr) / floor_size:5.2f}",
                flush=True,
            )
        # toonbake's PNG writer (ISA-L deflate, levels 0-3) beside libpng
        # through OpenImageIO (zlib level 1, "up" filter), which it replaced.
        for level in (0, 1, 2, 3):
            t = best(lambda: write_image(png, pixels, dtype="uint16", compression=str(level)), repeat)
            print(
                f"{'PNG16 ISA-L ' + str(level):24} {t:6.3f} {t / floor:6.2f} {os.path.getsize(png) / 1e6:6.1f} {os.path.getsize(png) / floor_size:5.2f}",
                flush=True,
            )
        t = best(lambda: _libpng_write(png, pixels), repeat)
        print(
            f"{'PNG16 libpng zlib 1':24} {t:6.3f} {t / floor:6.2f} {os.path.getsize(png) / 1e6:6.1f} {os.path.getsize(png) / floor_size:5.2f}",
            flush=True,
        )
        pair = [(exr, pixels, {"dtype": "float"}), (png, pixels, {"dtype": "uint16"})]
        serial = best(lambda: write_images(pair, threads=1), repeat)
        parallel = best(lambda: write_images(pair), repeat)
        print(
            f"pair EXR ISA-L {default} + PNG16 ISA-L 1: serial {serial:.3f} s ({serial / floor:.2f} floor), parallel {parallel:.3f} s ({parallel / floor:.2f} floor), speedup {serial / parallel:.2f}"
        )


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="small meshes and maps (a smoke run)")
    parser.add_argument("--only", choices=["load", "write"])
    parser.add_argument("--repeat", type=int, default=3, help="runs per figure; the best is reported")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        if args.only != "write":
            bench_load(tmp, [5] if args.quick else [7, 8], args.repeat)
        if args.only != "load":
            bench_write(tmp, [512] if args.quick else [2048, 4096], args.repeat)


if __name__ == "__main__":
    main()
