"""Chart count, seam length and UV coverage of the unwrap, per ``--charts``
setting, on the shared scans and procedural sculpts.

    python bench/bench_charts.py [--faces default,6000] [--charts xatlas,auto] [--meshes a,b] [--size 1024]

Each mesh is decimated as ``toonbake bake`` does (``--faces``; ``default``:
bake's own default face count for that mesh) and unwrapped
with bake's gutter for ``--size``. Columns: charts; seam, the 3D length of
chart-border edges (the welded mesh's own open boundary left out) over the
total edge length; cover, the fraction of the ``size``-square map whose
texels the charts cover (rasterised); stretch, the area-weighted RMS of
log(UV area / 3D area) over the mesh's mean (0: one texel density); L2 and
Linf, Sander et al.'s texture stretch of each chart (toonbake.unwrap.stretch:
area-weighted over the mesh, and the worst chart's; 1: isometric); crease, the fraction of crease edges
(over bake's 60 deg) lying on a seam, which stays 1.0 whatever the chart
options, since unwrap cuts creases before xatlas sees the mesh; and
the unwrap's seconds. Shared meshes missing from /work/shared/meshes are
skipped.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

from toonbake import procedural  # noqa: E402
from toonbake.bake import BakeSettings, ring_count, target_faces  # noqa: E402
from toonbake.conventions import auto_edge_step  # noqa: E402
from toonbake.geometry import boundary_edges, crease_edges  # noqa: E402
from toonbake.meshio import Mesh, load_mesh  # noqa: E402
from toonbake.raster import rasterize  # noqa: E402
from toonbake.simplify import decimate  # noqa: E402
from toonbake.unwrap import stretch, unwrap  # noqa: E402

SHARED = os.environ.get("TOONBAKE_SHARED_MESHES", "/work/shared/meshes")
SCANS = ("stanford-bunny", "homer", "spot", "suzanne", "rocker-arm", "fandisk")
CREASE_ANGLE = 60.0


def bumpy_shape(subdivisions: int = 6) -> Mesh:
    """An icosphere with product-of-sines bumps (as bench/bench_bake.py)."""
    s = procedural.icosphere(subdivisions)
    n = s.vertices
    bump = 0.02 * np.sin(20 * n[:, 0]) * np.sin(20 * n[:, 1]) * np.sin(20 * n[:, 2])
    return Mesh(vertices=n * (1 + bump)[:, None], faces=s.faces)


def high_mesh(name: str) -> Mesh | None:
    if name == "rock":
        return procedural.noisy_rock(100)  # 120k faces
    if name == "bumpy":
        return bumpy_shape(6)
    path = os.path.join(SHARED, f"{name}.obj")
    return load_mesh(path) if os.path.exists(path) else None


def gutter(size: int) -> int:
    """The gutter toonbake.bake.prepare_low gives unwrap at the defaults."""
    settings = BakeSettings(size=size)
    step = int(np.ceil(auto_edge_step(size, size))) if ring_count(settings) else 0
    return max(1, settings.padding // 4, 2 * step)


def measure(vertices, faces, uw, size: int) -> dict:
    """Charts, relative seam length, coverage and creases-on-seams of ``uw``."""
    welded = uw.source[uw.faces]  # output faces in input vertex indices
    seam = boundary_edges(uw.faces) & ~boundary_edges(welded)
    p = vertices[welded]
    length = np.linalg.norm(np.roll(p, -1, axis=1) - p, axis=2)
    # Interior edges are seen from both faces, seams included: halves cancel.
    ratio = length[seam].sum() / length.sum()
    crease = crease_edges(vertices, faces, CREASE_ANGLE)
    raster = rasterize(uw.uvs[uw.faces], size, size)
    # Area distortion: the area-weighted RMS of log(UV area / 3D area), each
    # face's ratio over the whole mesh's (0: every face at the same scale).
    e1, e2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area3d = 0.5 * np.linalg.norm(np.cross(e1, e2), axis=1)
    q = uw.uvs[uw.faces]
    u1, u2 = q[:, 1] - q[:, 0], q[:, 2] - q[:, 0]
    area_uv = 0.5 * np.abs(u1[:, 0] * u2[:, 1] - u1[:, 1] * u2[:, 0])
    ok = (area3d > 0) & (area_uv > 0)
    # Sander's stretch per chart (UV-connected faces), at the chart's own
    # scale: the packing's uniform scale is not distortion.
    chart = _charts(uw.faces, len(uw.uvs))
    corners = np.arange(3 * len(q)).reshape(-1, 3)
    l2 = np.array(
        [
            stretch(p[chart == c].reshape(-1, 3), q[chart == c].reshape(-1, 2), corners[: (chart == c).sum()])
            for c in range(int(chart.max()) + 1)
        ]
    )
    weight = np.bincount(chart, weights=area3d)
    log_ratio = np.log(area_uv[ok] / area3d[ok]) - np.log(area_uv.sum() / area3d.sum())
    return {
        "stretch": float(np.sqrt(np.average(log_ratio**2, weights=area3d[ok]))),
        "charts": uw.charts,
        "l2": float(np.sqrt(np.average(l2[:, 0] ** 2, weights=weight))),
        "linf": float(l2[:, 0].max()),
        "seam": float(ratio),
        "cover": float(raster.covered.mean()),
        "crease": float((seam & crease).sum() / crease.sum()) if crease.any() else 1.0,
    }


def _charts(faces, n):
    """(F,) chart label of each face: faces joined by a shared UV edge."""
    import scipy.sparse as sp
    from scipy.sparse.csgraph import connected_components

    e = np.sort(np.stack([faces, np.roll(faces, -1, axis=1)], axis=2), axis=2).reshape(-1, 2)
    key = e[:, 0] * n + e[:, 1]
    order = np.argsort(key, kind="stable")
    same = np.flatnonzero(key[order][1:] == key[order][:-1])
    a, b = order[same] // 3, order[same + 1] // 3
    return connected_components(sp.coo_matrix((np.ones(len(a)), (a, b)), shape=(len(faces),) * 2), directed=False)[1]


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--faces", default="default,6000")
    parser.add_argument("--charts", default="xatlas,auto")
    parser.add_argument("--meshes", default=",".join(SCANS + ("rock", "bumpy")))
    parser.add_argument("--size", type=int, default=1024)
    args = parser.parse_args(argv)
    settings = [c if not c.replace(".", "", 1).isdigit() else float(c) for c in args.charts.split(",")]
    pad = gutter(args.size)
    print(
        f"{'mesh':16} {'faces':>5} {'charts':>8} {'n':>4} {'seam':>6} {'cover':>6} {'stretch':>7} {'L2':>6} {'Linf':>6} {'crease':>6} {'s':>5}"
    )
    for name in args.meshes.split(","):
        high = high_mesh(name)
        if high is None:
            print(f"{name:16} (missing)")
            continue
        seen = set()
        for target in (
            target_faces(len(high.faces), BakeSettings()) if n == "default" else int(n) for n in args.faces.split(",")
        ):
            if min(target, len(high.faces)) in seen:
                continue  # already low (suzanne): one row set
            seen.add(min(target, len(high.faces)))
            if target < len(high.faces):
                vertices, faces = decimate(high.vertices, high.faces, target)
            else:
                vertices, faces = high.vertices, high.faces  # already low (suzanne)
            for charts in settings:
                t0 = time.perf_counter()
                uw = unwrap(
                    vertices, faces, resolution=args.size, padding=pad, crease_angle=CREASE_ANGLE, charts=charts
                )
                m = measure(vertices, faces, uw, args.size)
                print(
                    f"{name:16} {len(faces):5d} {str(charts):>8} {m['charts']:4d} {m['seam']:6.3f} {m['cover']:6.3f} {m['stretch']:7.3f} {m['l2']:6.3f} {m['linf']:6.2f} {m['crease']:6.3f} {time.perf_counter() - t0:5.1f}",
                    flush=True,
                )


if __name__ == "__main__":
    main()
