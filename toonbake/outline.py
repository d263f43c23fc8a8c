"""Screen-space lines of a traced view (a preview's, over
:mod:`toonbake.camera`): outlines found in the rendered buffers (after Saito
& Takahashi 1990, which the paper cites) and the mesh's crease edges drawn as
lines. :func:`line_coverage` runs both passes on a camera's
:class:`toonbake.camera.Surface`.

Sample images
    Every pass runs on one *sample image* at a time: sample k of every pixel
    (:func:`toonbake.raster.sample_offsets`), a regular grid at one-pixel
    spacing shifted by that sample's offset. Running each pass per sample
    image and averaging the results is supersampling of the whole image (an
    accumulation buffer), so widths and thresholds stay in screen pixels at
    any ``--samples``.

Outlines
    An outline pixel is one side of a discontinuity between 4-neighbours
    p and q of a sample image:

    * coverage: one hit the mesh, the other missed (the silhouette against
      the background). Both sides are marked, so the line lies across the
      silhouette, half over the mesh and half outside it, where the image's
      alpha becomes the line's coverage;
    * depth: both hit faces that share no (welded) vertex, and neither
      point lies near the other's face plane: the distance *along the ray*
      from q's hit point to p's face plane, and p's to q's, both exceed
      ``DEPTH_TOLERANCE`` x R (R the framing radius). A plane at any slant
      predicts its own neighbours exactly and adjacent faces never count, so
      only occluding contours pass: an ear in front of a body, a box in
      front of a wall;
    * normal: eqs. 1-2 of the paper, with ``|L_c|`` in place of the signed
      ``L_c`` so that both sides of a crease are marked and the line is
      centred on it, as the other two tests centre theirs (misses are
      copies of X, as in an atlas). A pixel is marked where both the
      encoded *geometric* normals of the hit faces and (within a pixel) the
      interpolated shading normals give ``M > NORMAL_THRESHOLD``, in groups
      of at least ``MIN_NORMAL_MARKS`` pixels: the faces fold *and* the
      shading jumps. Interpolated normals alone also answer to their kinks
      (a Laplacian sees a change of slope: a decimated mesh's sliver
      triangles grow hairs), face normals alone to every facet of a
      low-poly proxy that its normal map smooths over.

    The marked pixels sit half a pixel either side of the discontinuity, so
    a sample at distance d (pixels) from the nearest marked one is about
    ``d + 0.5`` from the discontinuity, and a box-filtered line of width w
    centred on it covers ``clamp(w / 2 - d, 0, 1)`` of the sample.

Crease lines
    The welded mesh's edges whose two faces meet at more than the crease
    angle (dihedral angle between the face normals), projected to the
    screen and cut into pieces at most a pixel long; a piece is kept where
    the ray to its midpoint reaches it (depth test against the scene, not
    the buffer, so a line on a grazing face is not lost), and each kept
    piece covers ``clamp(w / 2 + 0.5 - d, 0, 1)`` of a sample at distance d
    from it (a capsule with a one-pixel box-filtered edge).

Everything is vectorised numpy; images are ``(H, W)`` float32 or bool, row 0
at the top, geometry float64.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from toonbake.errors import OptionError

#: Default line width in screen pixels.
DEFAULT_WIDTH = 1.5
#: Depth test: occluding contours where the depth gap exceeds this fraction
#: of the framing radius (2%: parts closer together than a fiftieth of the
#: object's size are not told apart).
DEPTH_TOLERANCE = 0.02
#: Normal test: M (eq. 2, unsigned) over one screen pixel above which a
#: normal discontinuity is outlined. A step of angle a between two normals
#: gives M = max_c |dN_c| / 6 with |dN| = 2 sin(a/2), at least
#: sin(a/2) / (3 sqrt 3): 0.096 at 60 degrees, the
#: default crease angle, so every such edge is drawn, while the facets of a
#: smooth low-poly surface (a few degrees apart) stay far below it.
NORMAL_THRESHOLD = 0.08
#: Normal-test marks in 8-connected groups of fewer pixels than this are
#: dropped: specks where tiny faces meet at a pixel, never a line.
MIN_NORMAL_MARKS = 4


@dataclass(frozen=True)
class Lines:
    """What a preview draws over its shading.

    width : line width, screen pixels; color : RGB display values in [0, 1];
    outline : draw the outlines; creases : draw the crease lines (edges
    sharper than ``crease_angle`` degrees).
    """

    width: float = DEFAULT_WIDTH
    color: tuple = (0.0, 0.0, 0.0)
    outline: bool = True
    creases: bool = False
    crease_angle: float = 60.0

    def __post_init__(self) -> None:
        if not (math.isfinite(self.width) and 0.0 < self.width <= 64.0):
            raise OptionError("outline_width", f"must be more than 0 and at most 64 pixels, not {self.width:g}")
        if not (0.0 <= self.crease_angle <= 180.0):
            raise OptionError("crease_angle", f"must be 0 to 180 degrees, not {self.crease_angle:g}")

    @property
    def any(self) -> bool:
        return self.outline or self.creases


def _pairs(a: np.ndarray, axis: int) -> tuple[np.ndarray, np.ndarray]:
    """The two members of every neighbour pair along ``axis`` (0: rows, 1: columns)."""
    return (a[:-1], a[1:]) if axis == 0 else (a[:, :-1], a[:, 1:])


def _mark(pair: np.ndarray, axis: int, out: np.ndarray) -> None:
    """Mark both pixels of the pairs where ``pair`` is True."""
    if axis == 0:
        out[:-1] |= pair
        out[1:] |= pair
    else:
        out[:, :-1] |= pair
        out[:, 1:] |= pair


def _plane_gap(points, normals, rays, p, q) -> np.ndarray:
    """Distance along q's ray from q's point to p's face plane."""
    along = np.abs(np.einsum("...k,...k->...", rays[q], normals[p]))
    offset = np.abs(np.einsum("...k,...k->...", points[q] - points[p], normals[p]))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(along > 1e-9, offset / along, np.inf)


def normal_response(normals: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """M of eqs. 1-2 with ``|L_c|`` on the encoded ``normals`` (H, W, 3) of
    one sample image, misses counting as copies of X: (H, W) float32."""
    encoded = np.where(hit[..., None], (normals.astype(np.float32) + 1.0) * 0.5, 0.0).astype(np.float32)
    pad = np.pad(encoded, ((1, 1), (1, 1), (0, 0)), mode="edge")
    valid = np.pad(hit, 1, mode="edge")
    h, w = hit.shape
    total = np.zeros_like(encoded)
    count = np.zeros(hit.shape, np.float32)
    for dy in (0, 1, 2):
        for dx in (0, 1, 2):
            if dy == dx == 1:
                continue
            total += pad[dy : dy + h, dx : dx + w]
            count += valid[dy : dy + h, dx : dx + w]
    laplacian = (count[..., None] * encoded - total) / 3.0
    return np.where(hit, np.abs(laplacian).max(axis=-1) / 3.0, 0.0).astype(np.float32)


def outline_pixels(points, face_normals, normals, rays, hit, faces, *, radius: float) -> np.ndarray:
    """The outline pixels (module notes) of one sample image: (H, W) bool.

    points : (H, W, 3) hit points; face_normals : (H, W, 3) unit geometric
    normals of the hit faces; normals : (H, W, 3) unit interpolated normals;
    rays : (H, W, 3) unit ray directions; hit : (H, W) bool; faces :
    (H, W, 3) welded vertex indices of the hit faces; radius : the framing
    radius.
    """
    from scipy import ndimage

    shading = ndimage.binary_dilation(normal_response(normals, hit) > NORMAL_THRESHOLD, structure=np.ones((3, 3), bool))
    marked = _drop_specks((normal_response(face_normals, hit) > NORMAL_THRESHOLD) & shading)
    tolerance = DEPTH_TOLERANCE * radius
    rows, cols = np.indices(hit.shape)
    for axis in (0, 1):
        a, b = _pairs(hit, axis)
        _mark(a != b, axis, marked)
        both = a & b
        (rp, rq), (cp, cq) = _pairs(rows, axis), _pairs(cols, axis)
        p, q = (rp[both], cp[both]), (rq[both], cq[both])
        apart = ~np.any(faces[p][:, :, None] == faces[q][:, None, :], axis=(1, 2))
        p, q = (p[0][apart], p[1][apart]), (q[0][apart], q[1][apart])
        gap = np.minimum(_plane_gap(points, face_normals, rays, p, q), _plane_gap(points, face_normals, rays, q, p))
        contour = np.zeros(both.shape, bool)
        contour.reshape(-1)[np.flatnonzero(both)[apart][gap > tolerance]] = True
        _mark(contour, axis, marked)
    return marked


def _drop_specks(marked: np.ndarray) -> np.ndarray:
    if not marked.any():
        return marked
    from scipy import ndimage

    labels, count = ndimage.label(marked, structure=np.ones((3, 3), bool))
    sizes = np.bincount(labels.reshape(-1), minlength=count + 1)
    sizes[0] = 0
    return sizes[labels] >= MIN_NORMAL_MARKS


def falloff(marked: np.ndarray, width: float) -> np.ndarray:
    """Line coverage ``clamp(w / 2 - d, 0, 1)`` at distance d (pixels) from
    the nearest marked pixel: (H, W) float32."""
    if not marked.any():
        return np.zeros(marked.shape, np.float32)
    from scipy import ndimage

    distance = ndimage.distance_transform_edt(~marked)
    return np.clip(width / 2.0 - distance, 0.0, 1.0).astype(np.float32)


def crease_edges(vertices: np.ndarray, faces: np.ndarray, angle: float) -> np.ndarray:
    """The welded mesh's edges whose two faces' normals differ by more than
    ``angle`` degrees: ``(E, 2, 3)`` float64 end points."""
    from toonbake.geometry import face_normals, weld

    unique, index = weld(vertices)
    wf = index[np.asarray(faces)]
    fn = face_normals(unique, wf)
    fn /= np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    a, b = wf.reshape(-1), np.roll(wf, -1, axis=1).reshape(-1)
    key = np.minimum(a, b) * (len(unique) + 1) + np.maximum(a, b)
    order = np.argsort(key, kind="stable")
    k = key[order]
    first = np.flatnonzero(
        (k[1:] == k[:-1]) & np.r_[True, k[1:-1] != k[:-2]]
    )  # the first two faces of each shared edge
    e0, e1 = order[first], order[first + 1]
    sharp = np.einsum("ij,ij->i", fn[e0 // 3], fn[e1 // 3]) < math.cos(math.radians(angle))
    e = e0[sharp]
    return np.stack([unique[a[e]], unique[b[e]]], axis=1)


def segment_coverage(p0: np.ndarray, p1: np.ndarray, shape: tuple[int, int], offset, width: float) -> np.ndarray:
    """Anti-aliased lines ``p0 -> p1`` ((S, 2) pixel coordinates, x right,
    y down) of ``width`` pixels at the samples ``(i, j) + offset`` of an
    ``shape`` = (H, W) sample image: (H, W) float32 coverage, the max over
    the segments of ``clamp(w / 2 + 0.5 - d, 0, 1)``."""
    height, width_px = shape
    out = np.zeros(shape, np.float32)
    if len(p0) == 0:
        return out
    ox, oy = float(offset[0]), float(offset[1])
    reach = width / 2.0 + 0.5
    lo = np.floor(np.minimum(p0, p1) - reach - np.array([ox, oy])).astype(np.int64) + 1
    hi = np.floor(np.maximum(p0, p1) + reach - np.array([ox, oy])).astype(np.int64)
    lo = np.maximum(lo, 0)
    hi = np.minimum(hi, [width_px - 1, height - 1])
    nx, ny = hi[:, 0] - lo[:, 0] + 1, hi[:, 1] - lo[:, 1] + 1
    keep = (nx > 0) & (ny > 0)
    p0, p1, lo, nx, ny = p0[keep], p1[keep], lo[keep], nx[keep], ny[keep]
    counts = nx * ny
    seg = np.repeat(np.arange(len(p0)), counts)
    local = np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)
    cx = lo[seg, 0] + local % nx[seg]
    cy = lo[seg, 1] + local // nx[seg]
    point = np.stack([cx + ox, cy + oy], axis=1)
    a, d = p0[seg], (p1 - p0)[seg]
    length2 = np.einsum("ij,ij->i", d, d)
    t = np.clip(np.einsum("ij,ij->i", point - a, d) / np.maximum(length2, 1e-30), 0.0, 1.0)
    distance = np.linalg.norm(point - a - t[:, None] * d, axis=1)
    value = np.clip(reach - distance, 0.0, 1.0).astype(np.float32)
    np.maximum.at(out, (cy, cx), value)
    return out


def line_coverage(scene, camera, surface, lines: Lines) -> np.ndarray:
    """Coverage of the outlines and crease lines (module notes) at every
    pixel sample of a traced view: ``(H, W, K)`` float32 in [0, 1], each pass
    run per sample image.

    scene : :class:`toonbake.camera.MeshScene`; camera : the
    :class:`toonbake.camera.Camera` traced; surface : its
    :class:`toonbake.camera.Surface` (:func:`toonbake.camera.trace`)."""
    from toonbake.raster import sample_offsets

    offsets = sample_offsets(surface.samples)
    out = np.zeros(surface.prim.shape, np.float32)
    height, width = out.shape[:2]
    welded, face_normals = scene.welded
    pieces = visible_creases(scene, camera, lines.crease_angle) if lines.creases else None
    for k, offset in enumerate(offsets):
        if lines.outline:
            one = surface.sample(k)
            hit, prim = one.hit[:, :, 0], np.maximum(one.prim[:, :, 0], 0)
            xy = np.stack(np.meshgrid(np.arange(width) + offset[0], np.arange(height) + offset[1]), axis=-1)
            _, directions, _ = camera.rays(xy)
            normals = one.interpolate(scene.corner_normals)[:, :, 0]
            normals /= np.maximum(np.linalg.norm(normals, axis=-1, keepdims=True), 1e-30)
            marked = outline_pixels(
                scene.points(one)[:, :, 0],
                face_normals[prim],
                normals,
                directions.reshape(height, width, 3),
                hit,
                welded[prim],
                radius=camera.frame.radius,
            )
            out[:, :, k] = falloff(marked, lines.width)
        if pieces is not None:
            np.maximum(out[:, :, k], segment_coverage(*pieces, (height, width), offset, lines.width), out=out[:, :, k])
    return out


def visible_creases(scene, camera, angle: float) -> tuple[np.ndarray, np.ndarray]:
    """The visible parts of the mesh's crease edges in pixel coordinates:
    ``(p0 (S, 2), p1 (S, 2))``, pieces at most a pixel long, each kept where
    the camera's ray to its midpoint reaches it."""
    edges = crease_edges(scene.mesh.vertices, scene.mesh.faces, angle)
    if len(edges) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    ends = camera.project(edges.reshape(-1, 3)).reshape(-1, 2, 2)
    pieces = np.maximum(1, np.ceil(np.linalg.norm(ends[:, 1] - ends[:, 0], axis=1)).astype(np.int64))
    edge = np.repeat(np.arange(len(edges)), pieces)
    start = np.repeat(np.cumsum(pieces) - pieces, pieces)
    f0 = ((np.arange(len(edge)) - start) / pieces[edge])[:, None]
    f1 = f0 + 1.0 / pieces[edge][:, None]
    a, b = edges[edge, 0], edges[edge, 1] - edges[edge, 0]
    origins, directions, distance = camera.rays_to(a + 0.5 * (f0 + f1) * b)
    slack = 1e-3 * camera.frame.radius  # Embree's float32 hits on the edge's own faces
    hits = scene.rays.intersect(origins, directions, distance + slack)
    keep = ~hits.hit | (hits.t >= distance - slack)
    return camera.project(a[keep] + f0[keep] * b[keep]), camera.project(a[keep] + f1[keep] * b[keep])
