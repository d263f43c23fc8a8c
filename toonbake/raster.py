"""UV rasterisation: which low triangle covers each texel sample, and where.

Pixel coordinates are those of :mod:`toonbake.conventions` (texel (i, j)
covers ``[i, i+1] x [j, j+1]``, centre ``(i + 0.5, j + 0.5)``).

Coverage is *conservative*: a texel that a triangle overlaps at all gets a
real sample, not only the texels whose sample points fall inside. Texels at
chart borders, where bilinear filtering and mip-mapping read, therefore hold
the true surface value rather than a dilated neighbour's:

* every sub-texel sample point inside a triangle is a sample (barycentrics of
  that point; a point on a shared edge goes to one triangle only);
* a texel overlapped by triangles but with none of its sample points inside
  any of them gets one sample at the point of the overlapping triangles
  nearest its centre;
* with ``border`` given, a sample within :data:`BORDER_INSET` texels of a
  chart's border edge moves to that distance inside. A chart border runs
  along a crease or a seam, where surfaces on both sides are equally near a
  point *on* it and a ray would pick either at random (dashed outlines
  along every chart after shading); a fiftieth of a texel inside, the
  chart's own side is the nearer one. Edges inside a chart are left alone.

Candidates come from scanlines: for each triangle and texel row the exact
x-extent of the triangle within the row, so slivers cost what they cover,
not their bounding box. The spans are walked by compiled loops
(:mod:`toonbake.kernels`): one pass finds each sample's owner, a second
lists the samples, with no per-candidate temporaries.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toonbake import kernels
from toonbake.conventions import ring_owners, uv_to_pixel

_CHUNK = 1 << 19  # candidate sample points per chunk (bounds memory, balances threads)
#: Rows (samples, texels) from which the row copies and the ring dilation
#: run in two halves on two threads (serial kernels without the GIL: the
#: bake rasterises in a forked process too, where numba's own thread pool
#: must not run). The halves are exact: each writes rows of its own.
_HALVES_FROM = 1 << 20
#: Samples up to which the rasteriser's second pass runs in two ranges of
#: chunks on two threads (a 4096^2 map at one sample a texel); the second
#: range's samples are held apart for a moment (0.2 GiB at this size), so
#: larger maps keep one pass and their memory.
_PARALLEL_EMIT_SAMPLES = 1 << 24
#: Samples closer than this (in texels) to a chart's border edge are moved to
#: this distance inside it (see :func:`rasterize`).
BORDER_INSET = 0.02
#: Faces unfolded around each end of a chart's border edge (a vertex has
#: about six; the chart itself holds one or more of them).
_FAN_STEPS = 6
#: A sample claimed by two triangles is an overlap, not a shared edge, when
#: its smallest barycentric is above this in both: a point on a shared edge
#: has 0 in both (up to rounding, far below this).
OVERLAP_DEPTH = 1e-4


@dataclass(frozen=True)
class Raster:
    """Texel samples of a UV layout on a ``width x height`` map.

    texel : (S,) int64 flat texel index ``row * width + column``
    triangle : (S,) int32 index of the low triangle sampled
    bary : (S, 3) float32 barycentrics of the sample in that triangle
    covered : (H, W) bool, chart texels (holding at least one sample of
        their own triangles)
    centre_covered : number of texels whose centre lies inside a triangle
    seam : (H, W) bool or None, gutter texels holding seam-aware samples
        (:func:`with_seams`); those samples follow the chart samples
    chart_samples : how many of the samples are chart texels' (the first ones)
    sample_id : (S,) int16 or None, which of the texel's sub-sample points
        (:func:`sample_offsets`) each sample is; -1 for the one sample at the
        nearest point of a texel none of whose points is inside
    basis : None, or ``(start, triangle (B,) int32, bary (B, 3) float32)``:
        samples ``start`` on lie across a seam; a tangent basis for them is
        their chart's, continued: ``triangle`` is the chart's face they were
        unfolded from, ``bary`` their (extrapolated) barycentrics in it
    own_fill : None, or the seam rings' :attr:`SeamSamples.own_fill`
    """

    width: int
    height: int
    texel: np.ndarray
    triangle: np.ndarray
    bary: np.ndarray
    covered: np.ndarray
    centre_covered: int
    seam: np.ndarray | None = None
    chart_samples: int | None = None
    sample_id: np.ndarray | None = None
    basis: tuple | None = None
    overlap_texels: int = 0
    overlap_pair: tuple | None = None
    own_fill: tuple | None = None

    def __post_init__(self):
        if self.chart_samples is None:
            object.__setattr__(self, "chart_samples", len(self.texel))

    @property
    def samples_per_texel(self) -> np.ndarray:
        """(H, W) int count of samples in each texel."""
        return np.bincount(self.texel, minlength=self.width * self.height).reshape(self.height, self.width)


def sample_offsets(samples: int) -> np.ndarray:
    """(K, 2) float64 sub-texel sample positions in [0, 1)^2 (x right, y down).

    One sample is the texel centre. A square count is a regular stratified
    grid; any other count is a Hammersley set (stratified in x, low
    discrepancy in y). Deterministic: no random numbers.
    """
    if samples < 1:
        raise ValueError("samples must be >= 1")
    root = int(round(np.sqrt(samples)))
    if root * root == samples:
        g = (np.arange(root) + 0.5) / root
        gx, gy = np.meshgrid(g, g)
        return np.stack([gx.ravel(), gy.ravel()], axis=1)
    k = np.arange(samples)
    bits = np.zeros(samples)
    base, value = 0.5, k.copy()
    while value.any():
        bits += base * (value & 1)
        value >>= 1
        base *= 0.5
    return np.stack([(k + 0.5) / samples, (bits + 0.5 / samples) % 1.0], axis=1)


def _row_spans(p: np.ndarray, height: int, width: int):
    """For triangles ``p`` (T, 3, 2) in pixel coordinates: every (triangle,
    row) pair and the first/last texel column the triangle touches in it."""
    if not len(p):
        e = np.zeros(0, np.int64)
        return e, e, e, e
    ymin = p[:, :, 1].min(axis=1)
    ymax = p[:, :, 1].max(axis=1)
    r0 = np.clip(np.floor(ymin), 0, height - 1).astype(np.int64)
    r1 = np.maximum(np.clip(np.ceil(ymax) - 1, 0, height - 1).astype(np.int64), r0)
    n = int((r1 - r0 + 1).sum())
    tri, row, c0, c1 = (np.empty(n, np.int64) for _ in range(4))
    ok = np.empty(n, bool)
    # The exact x-extent within each row: the corners inside the row and
    # the edges' crossings of its two bounding lines (compiled: one pass).
    kernels.row_spans(np.ascontiguousarray(p, dtype=np.float64), height, width, tri, row, c0, c1, ok)
    return tri[ok], row[ok], c0[ok], c1[ok]


def _narrow_spans(tri, row, c0, c1, allowed):
    """Spans cut to the first and last ``allowed`` (H, W) texel in them,
    those with none dropped: the seam rings are narrow bands, the unfolded
    triangles that reach them mostly lie beyond."""
    width = allowed.shape[1]
    pos = np.flatnonzero(allowed)
    base = row * width
    lo = np.searchsorted(pos, base + c0)
    hi = np.searchsorted(pos, base + c1, side="right")
    keep = hi > lo
    lo, hi, base = lo[keep], hi[keep], base[keep]
    return tri[keep], row[keep], pos[lo] - base, pos[hi - 1] - base


def _barycentric(p: np.ndarray, point: np.ndarray) -> np.ndarray:
    """Barycentrics (N, 3) of ``point`` (N, 2) in triangles ``p`` (N, 3, 2)."""
    e0, e1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    d = point - p[:, 0]
    det = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
    b1 = (d[:, 0] * e1[:, 1] - d[:, 1] * e1[:, 0]) / det
    b2 = (e0[:, 0] * d[:, 1] - e0[:, 1] * d[:, 0]) / det
    return np.stack([1.0 - b1 - b2, b1, b2], axis=1)


def _plane_coefficients(p: np.ndarray) -> np.ndarray:
    """(T, 2, 3) coefficients with ``b1 = c[0] . (x, y, 1)`` and
    ``b2 = c[1] . (x, y, 1)`` for triangles ``p`` (T, 3, 2); ``b0 = 1 - b1 - b2``."""
    e0, e1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    det = e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]
    x0, y0 = p[:, 0, 0], p[:, 0, 1]
    c1 = np.stack([e1[:, 1], -e1[:, 0], e1[:, 0] * y0 - e1[:, 1] * x0], axis=1) / det[:, None]
    c2 = np.stack([-e0[:, 1], e0[:, 0], e0[:, 1] * x0 - e0[:, 0] * y0], axis=1) / det[:, None]
    return np.stack([c1, c2], axis=1)


def _closest_barycentric(p: np.ndarray, point: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Barycentrics of the point of each triangle nearest ``point``, and the
    squared distance to it."""
    bary = _barycentric(p, point)
    best_b = bary.copy()
    best_d = np.where(np.all(bary >= 0, axis=1), 0.0, np.inf)
    for k in range(3):
        a, b = p[:, k], p[:, (k + 1) % 3]
        ab = b - a
        t = np.clip(np.einsum("ij,ij->i", point - a, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0, 1)
        d = np.sum((a + t[:, None] * ab - point) ** 2, axis=1)
        better = d < best_d
        cand = np.zeros_like(bary)
        cand[:, k] = 1.0 - t
        cand[:, (k + 1) % 3] = t
        best_b[better] = cand[better]
        best_d = np.where(better, d, best_d)
    return best_b, best_d


def _inset_floors(p: np.ndarray, border: np.ndarray, inset: float) -> np.ndarray:
    """(F, 3) the barycentric (of the opposite corner) below which a point is
    within ``inset`` pixels of edge k of triangle ``p`` (F, 3, 2); 0 where the
    edge is not flagged in ``border`` (F, 3)."""
    e0, e1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    area2 = np.abs(e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0])
    out = np.zeros(border.shape)
    for k in range(3):
        length = np.hypot(*(p[:, (k + 1) % 3] - p[:, k]).T)
        altitude = area2 / np.maximum(length, 1e-300)
        out[:, k] = np.where(border[:, k], np.minimum(inset / np.maximum(altitude, 1e-300), 1.0 / 3.0), 0.0)
    return out


def _inset_from_border(p: np.ndarray, bary: np.ndarray, border: np.ndarray, inset: float) -> np.ndarray:
    """Move barycentrics ``bary`` (N, 3) of points in pixel-space triangles
    ``p`` (N, 3, 2) at least ``inset`` pixels away from the edges flagged in
    ``border`` (N, 3) (edge k joins corners k and k+1)."""
    out = bary.astype(np.float64).copy()
    for k in range(3):
        m = (k + 2) % 3  # the corner opposite edge k; its coordinate measures the distance
        a, b = p[:, k], p[:, (k + 1) % 3]
        length = np.hypot(*(b - a).T)
        e0, e1 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
        altitude = np.abs(e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0]) / np.maximum(length, 1e-300)
        floor = np.minimum(inset / np.maximum(altitude, 1e-300), 1.0 / 3.0)
        move = border[:, k] & (out[:, m] < floor)
        if move.any():
            rest = 1.0 - out[move, m]
            scale = np.where(rest > 1e-12, (1.0 - floor[move]) / np.maximum(rest, 1e-300), 0.0)
            others = [j for j in range(3) if j != m]
            for j in others:
                out[move, j] = np.where(rest > 1e-12, out[move, j] * scale, (1.0 - floor[move]) / 2)
            out[move, m] = floor[move]
    return out


def rasterize(
    uv_corners: np.ndarray,
    width: int,
    height: int,
    *,
    samples: int = 1,
    border: np.ndarray | None = None,
    threads: int = 2,
    owners: tuple[np.ndarray, np.ndarray] | None = None,
    first_wins: bool = False,
) -> Raster:
    """Rasterise triangles given by their corner UVs ``(F, 3, 2)``.

    ``border`` (F, 3) bool marks chart-border edges (see
    :func:`toonbake.geometry.boundary_edges`); samples near them are moved
    inside (module notes). ``owners`` = ``(label (F,), texel_label (H, W))``
    int: a triangle samples only the texels whose label is its own (-1
    allows none); :func:`rasterize_seams` uses it.

    Degenerate (zero UV area) triangles are skipped. A sample several
    triangles claim goes to the triangle it lies deepest inside (ties: the
    lower index), so the result does not depend on chunking; but where it
    lies strictly inside (deeper than :data:`OVERLAP_DEPTH`) two or more,
    overlapping UVs, with ``first_wins`` the lowest index of those wins
    (mirrored halves then bake from one side, not texel by texel from
    either). Such texels are counted in :attr:`Raster.overlap_texels`.

    ``threads`` is accepted as before and unused. The compiled passes are
    serial kernels (the bake rasterises in a forked process too, where
    numba's thread pool must not run); large rasters run each in two
    halves on two Python threads (:data:`_HALVES_FROM`), the claims in two
    bands of rows, the samples in two ranges of chunks written in one
    pass's order, so the arrays are the one-pass arrays.
    """
    uv_corners = np.asarray(uv_corners, dtype=np.float64)
    p_all = uv_to_pixel(uv_corners, width, height)
    e0 = p_all[:, 1] - p_all[:, 0]
    e1 = p_all[:, 2] - p_all[:, 0]
    area2 = np.abs(e0[:, 0] * e1[:, 1] - e0[:, 1] * e1[:, 0])
    valid = np.flatnonzero((area2 > 1e-12) & np.all(np.isfinite(p_all), axis=(1, 2)))
    offsets = sample_offsets(samples)
    k = len(offsets)

    tri, row, c0, c1 = _row_spans(p_all[valid], height, width)
    tri = valid[tri]
    if owners is not None:
        tri, row, c0, c1 = _narrow_spans(tri, row, c0, c1, np.asarray(owners[1]).reshape(height, width) >= 0)
    coef = np.zeros((len(p_all), 2, 3))
    coef[valid] = _plane_coefficients(p_all[valid])
    if owners is not None:
        own_label = np.asarray(owners[0], dtype=np.int32)
        texel_label = np.asarray(owners[1], dtype=np.int32).reshape(-1)
    else:
        own_label = texel_label = np.zeros(0, np.int32)
    n_texels = width * height
    # Two passes over the spans: the first finds each sample key's owner
    # (the deepest triangle, ties the lowest: independent of the order),
    # the second lists the owned samples in the order the chunked numpy
    # form listed them (chunks of about _CHUNK candidate points, in each the
    # sample points one after another), so the output is the same array.
    winner = np.full(n_texels * k, -1, np.int32)
    shared = np.zeros(n_texels * k, bool)

    def claim(spans):
        return kernels.claim_samples(
            tri[spans],
            row[spans],
            c0[spans],
            c1[spans],
            coef,
            offsets,
            width,
            own_label,
            texel_label,
            first_wins,
            OVERLAP_DEPTH,
            winner,
            shared,
        )

    if len(tri) * k >= _HALVES_FROM // 16 and height > 1:
        # Two bands of rows on two threads: a key's claims all come from its
        # own row's spans, and its owner does not depend on their order, so
        # the counts add up and the owners are one pass's.
        top = row < height // 2
        counts = _both(lambda: claim(top), lambda: claim(~top))
        n_keys, n_involved, n_unclaimed = (int(a + b) for a, b in zip(*counts))
    else:
        n_keys, n_involved, n_unclaimed = claim(slice(None))
    per_span = (c1 - c0 + 1) * k
    bounds = np.searchsorted(np.cumsum(per_span), np.arange(_CHUNK, per_span.sum() + _CHUNK, _CHUNK))
    cuts = np.r_[0, bounds[:-1] + 1, len(tri)] if len(bounds) else np.array([0, len(tri)])
    # The samples, and room after them for the edge samples (at most one a
    # candidate texel with no point inside).
    total = n_keys + n_unclaimed
    texel = np.empty(total, np.int64)
    sample_id = np.empty(total, np.int16)
    triangle = np.empty(total, np.int32)
    bary = np.empty((total, 3), np.float32)
    inv_key = np.empty(n_involved, np.int64)
    inv_tri = np.empty(n_involved, np.int32)
    inv_depth = np.empty(n_involved)
    touch_texel = np.empty(n_unclaimed, np.int64)
    touch_tri = np.empty(n_unclaimed, np.int32)
    cuts = cuts.astype(np.int64)

    def emit(chunks, outputs):
        return kernels.emit_samples(
            tri, row, c0, c1, cuts[chunks], coef, offsets, width, own_label, texel_label, winner, shared, *outputs
        )

    outputs = (texel, sample_id, triangle, bary, inv_key, inv_tri, inv_depth, touch_texel, touch_tri)
    half = (len(cuts) - 1) // 2
    if half and n_keys <= _PARALLEL_EMIT_SAMPLES:
        # The chunks in two ranges on two threads, the second into arrays
        # of its own (at most its candidates' samples) copied in after the
        # first's: the order of one pass, with the samples of one more
        # range in memory for a moment (so only up to _PARALLEL_EMIT_SAMPLES).
        room = int(per_span[cuts[half] :].sum())  # its candidates: each writes at most one row of each output
        second = tuple(np.empty((min(room, len(a)),) + a.shape[1:], a.dtype) for a in outputs)
        (e1, n1, m1), (e2, n2, m2) = _both(
            lambda: emit(slice(0, half + 1), outputs), lambda: emit(slice(half, None), second)
        )
        for start, stop, group in ((n1, n2, slice(0, 4)), (m1, m2, slice(4, 7)), (e1, e2, slice(7, 9))):
            for a, b in zip(outputs[group], second[group]):
                a[start : start + stop] = b[:stop]
        n_touch = e1 + e2
        del second
    else:
        n_touch = emit(slice(None), outputs)[0]
    winner = shared = None  # freed (the closures above see these names)
    overlap_texels, overlap_pair = _overlaps(inv_key, inv_tri.astype(np.int64), inv_depth, k)

    if k == 1:
        centre_covered = n_keys
    else:
        centre_covered = int(rasterize_centres(p_all[valid], width, height).sum())

    # Texels overlapped by a triangle but with no sample point inside any.
    touch_texel, touch_tri = touch_texel[:n_touch], touch_tri[:n_touch]
    if len(touch_texel):
        centre = np.stack([touch_texel % width + 0.5, touch_texel // width + 0.5], axis=1).astype(np.float64)
        b_edge, dist = _closest_barycentric(p_all[touch_tri], centre)
        order = np.lexsort((touch_tri, dist, touch_texel))
        touch_texel, touch_tri, b_edge = touch_texel[order], touch_tri[order], b_edge[order]
        first = np.r_[True, touch_texel[1:] != touch_texel[:-1]]
        touch_texel, touch_tri, b_edge = touch_texel[first], touch_tri[first], b_edge[first]
    n = n_keys + len(touch_texel)
    texel[n_keys:n] = touch_texel
    sample_id[n_keys:n] = -1
    triangle[n_keys:n] = touch_tri
    if len(touch_texel):
        bary[n_keys:n] = b_edge
    texel, sample_id, triangle, bary = texel[:n], sample_id[:n], triangle[:n], bary[:n]
    if border is not None:
        border = np.asarray(border, dtype=bool)
        floor = _inset_floors(p_all, border, BORDER_INSET)
        close = np.empty(len(triangle), bool)
        kernels.near_border(triangle, bary, border, floor, close)
        near = np.flatnonzero(close)
        if len(near):
            # Only samples within the inset of a flagged edge move.
            bary[near] = _inset_from_border(p_all[triangle[near]], bary[near], border[triangle[near]], BORDER_INSET)
    covered = np.zeros(n_texels, dtype=bool)
    covered[texel] = True
    return Raster(
        width=width,
        height=height,
        texel=texel,
        triangle=triangle,
        bary=bary,
        covered=covered.reshape(height, width),
        centre_covered=centre_covered,
        sample_id=sample_id,
        overlap_texels=overlap_texels,
        overlap_pair=overlap_pair,
    )


def _overlaps(key, tri, depth, k):
    """``(texels, pair)`` of the samples ``key`` claimed more than once
    (keys ``texel * k + sample``, their triangles ``tri`` and depths): how
    many texels have a sample strictly inside two triangles, and the lowest
    two triangles at the first of them (None when there is none)."""
    deep = depth > OVERLAP_DEPTH
    key, tri = key[deep], tri[deep]
    order = np.lexsort((tri, key))
    key, tri = key[order], tri[order]
    twice = np.flatnonzero(key[1:] == key[:-1])
    if not len(twice):
        return 0, None
    first = twice[0]
    return int(len(np.unique(key[twice] // k))), (int(tri[first]), int(tri[first + 1]))


def rasterize_centres(p: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W) bool: texel centres inside any of the pixel-space triangles ``p``."""
    p = np.ascontiguousarray(p, dtype=np.float64)
    tri, row, c0, c1 = _row_spans(p, height, width)
    mask = np.zeros(width * height, dtype=bool)
    kernels.centres_inside(p, tri, row, c0, c1, width, mask)
    return mask.reshape(height, width)


@dataclass(frozen=True)
class SeamSamples:
    """Samples of the seam-aware gutter (:func:`rasterize_seams`).

    texel : (S,) int64, triangle : (S,) int32 (the low triangle across the
    seam, whose surface the sample lies on), bary : (S, 3) float32 in that
    triangle; ring : (H, W) bool, the gutter texels within ``rings`` of a
    chart (whether or not a sample reached them); sample_id : (S,) int16
    as :attr:`Raster.sample_id`; crease : (S,) bool, the sample lies
    across a crease (over ``crease_angle``) from its chart; root : (S,)
    int32 the chart's face it was unfolded from, root_bary : (S, 3)
    float32 its barycentrics in that face's UV triangle (outside it). Chart texels
    the chart covers only partly get samples here too, at their points
    outside the chart. own_fill : (targets, sources) (n,) int64 flat, the
    ring texels no sample reached and the nearest texel of their own chart
    (:func:`own_chart_fill`).
    """

    texel: np.ndarray
    triangle: np.ndarray
    bary: np.ndarray
    ring: np.ndarray
    sample_id: np.ndarray
    crease: np.ndarray
    root: np.ndarray
    root_bary: np.ndarray
    own_fill: tuple = (np.zeros(0, np.int64), np.zeros(0, np.int64))

    @classmethod
    def none(cls, height: int, width: int) -> SeamSamples:
        """No seam samples on a ``width x height`` map."""
        s = np.zeros(0, np.int64)
        return cls(
            s,
            s.astype(np.int32),
            np.zeros((0, 3), np.float32),
            np.zeros((height, width), bool),
            s.astype(np.int16),
            s.astype(bool),
            s.astype(np.int32),
            np.zeros((0, 3), np.float32),
        )


def with_seams(raster: Raster, seams: SeamSamples) -> Raster:
    """``raster`` with the seam samples: gutter samples appended after the
    chart texels' samples; in chart texels the chart covers only partly,
    where the surface runs on smoothly, the continuation's samples at the
    sub-sample points the chart leaves out (the chart's one nearest-point
    sample gives way to them), so the texel is sampled where the stencil
    and a bilinear lookup assume. Across a crease a chart texel keeps its
    own side's samples: it must render as its own face."""
    return join_seams([raster, seams])


def join_seams(parts: list) -> Raster:
    """:func:`with_seams` of ``parts = [raster, seams]``, emptying the list:
    each sample array of the two is freed as soon as its joined array is
    made (when nothing else holds it), and written into the joined array
    without a masked copy, so the chart samples and their join are not all
    in memory at once (at 8192^2, 1 GiB of samples)."""
    raster, seams = parts.pop(0), parts.pop(0)
    n = raster.width * raster.height
    covered = raster.covered.reshape(-1)
    inside = covered[seams.texel]
    # In chart texels: only true sub-sample points the chart did not claim
    # (compared over the few texels concerned, not every sample).
    candidate = inside & ~seams.crease & (seams.sample_id >= 0)
    concerned = np.zeros(n, dtype=bool)
    concerned[seams.texel[candidate]] = True
    own = concerned[raster.texel] & (raster.sample_id >= 0)
    points = int(max(raster.sample_id.max(initial=0), seams.sample_id.max(initial=0))) + 1
    key = raster.texel[own].astype(np.int64) * points + raster.sample_id[own]
    seam_key = seams.texel.astype(np.int64) * points + seams.sample_id
    extra = candidate & ~np.isin(seam_key, key)
    del concerned, own, key, seam_key
    resampled = np.zeros(n, dtype=bool)
    resampled[seams.texel[extra]] = True
    keep_chart = ~((raster.sample_id < 0) & resampled[raster.texel])
    del resampled
    gutter = ~inside
    seam = np.zeros(n, dtype=bool)
    seam[seams.texel[gutter]] = True
    n_chart, n_extra = int(keep_chart.sum()), int(extra.sum())
    basis = (
        n_chart,
        np.concatenate([seams.root[extra], seams.root[gutter]]),
        np.concatenate([seams.root_bary[extra], seams.root_bary[gutter]]),
    )
    names = ("bary", "texel", "triangle", "sample_id")  # largest first
    chart = {name: getattr(raster, name) for name in names}
    across = {name: getattr(seams, name) for name in names}
    meta = dict(
        width=raster.width,
        height=raster.height,
        covered=raster.covered,
        centre_covered=raster.centre_covered,
        overlap_texels=raster.overlap_texels,
        overlap_pair=raster.overlap_pair,
    )
    own_fill = seams.own_fill
    del raster, seams
    joined = {}
    for name in names:
        a, b = chart.pop(name), across.pop(name)
        out = np.empty((n_chart + n_extra + int(gutter.sum()),) + a.shape[1:], a.dtype)
        compress_rows(keep_chart, a, out[:n_chart])
        del a  # freed here, unless the caller still holds it
        out[n_chart : n_chart + n_extra] = b[extra]
        out[n_chart + n_extra :] = b[gutter]
        joined[name] = out
    return Raster(
        **meta,
        **joined,
        seam=seam.reshape(meta["height"], meta["width"]),
        chart_samples=n_chart + n_extra,
        basis=basis,
        own_fill=own_fill,
    )


def compress_rows(keep: np.ndarray, a: np.ndarray, out: np.ndarray) -> None:
    """``out[:] = a[keep]`` along the first axis (``np.compress``) for
    C-contiguous ``a`` and ``out``, by :func:`toonbake.kernels.copy_kept`
    over the rows as 4- or 2-byte words."""
    row_bytes = a.itemsize * int(np.prod(a.shape[1:], dtype=np.int64))
    word = np.uint32 if row_bytes % 4 == 0 else np.uint16 if row_bytes % 2 == 0 else None
    if word is None or not (a.flags.c_contiguous and out.flags.c_contiguous) or a.dtype != out.dtype or not row_bytes:
        np.compress(keep, a, axis=0, out=out)
        return
    keep = np.ascontiguousarray(keep, dtype=np.bool_)
    if len(keep) != len(a) or int(np.count_nonzero(keep)) != len(out):
        # numba does not check bounds: refuse before writing, as np.compress would
        raise ValueError(
            f"compress_rows: {len(keep)} flags for {len(a)} rows, {int(np.count_nonzero(keep))} kept for {len(out)}"
        )
    size = np.dtype(word).itemsize
    words = row_bytes // size
    src, dst = a.reshape(-1).view(word), out.reshape(-1).view(word)
    if len(keep) < _HALVES_FROM:
        kernels.copy_kept(keep, words, src, dst)
        return
    # Two halves of the rows, each into its own part of out (its kept rows
    # start after the first half's).
    mid = len(keep) // 2
    start = int(np.count_nonzero(keep[:mid]))
    _both(
        lambda: kernels.copy_kept(keep[:mid], words, src[: mid * words], dst[: start * words]),
        lambda: kernels.copy_kept(keep[mid:], words, src[mid * words :], dst[start * words :]),
    )


def _both(first, second) -> tuple:
    """``(first(), second())``, ``first`` on a new thread while ``second``
    runs here; either's error is raised here once both are done."""
    import threading

    done = []

    def run():
        try:
            done.append((True, first()))
        except BaseException as exc:  # re-raised below, in the caller's thread
            done.append((False, exc))

    worker = threading.Thread(target=run)
    worker.start()
    try:
        theirs = second()
    finally:
        worker.join()
    ok, mine = done[0]
    if not ok:
        raise mine
    return mine, theirs


def square_dilate(mask: np.ndarray, radius: int) -> np.ndarray:
    """(H, W) bool: some ``mask`` texel within ``radius`` rows and columns
    (:func:`toonbake.kernels.square_dilate`), large maps in two bands of
    rows on two threads, each band with the ``radius`` rows beyond it that
    reach into it (the same texels as one pass)."""
    out = np.empty_like(mask, dtype=np.bool_)
    height = mask.shape[0]
    if mask.size < _HALVES_FROM or height < 4 * radius + 2:
        kernels.square_dilate(mask, radius, out)
        return out
    mid = height // 2

    def top():
        band = np.empty((mid + radius, mask.shape[1]), np.bool_)
        kernels.square_dilate(mask[: mid + radius], radius, band)
        out[:mid] = band[:mid]

    def bottom():
        band = np.empty((height - mid + radius, mask.shape[1]), np.bool_)
        kernels.square_dilate(mask[mid - radius :], radius, band)
        out[mid:] = band[radius:]

    _both(top, bottom)
    return out


def chart_labels(faces: np.ndarray) -> np.ndarray:
    """(F,) int64 chart of each face: faces sharing a vertex index (a UV-split
    mesh splits vertices at chart borders) are one chart, numbered in the
    order of their first faces (:func:`toonbake.kernels.face_components`)."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    labels = np.empty(len(faces), np.int64)
    if len(faces):
        kernels.face_components(faces, int(faces.max()) + 1, labels)
    return labels


def rasterize_seams(
    vertices: np.ndarray,
    faces: np.ndarray,
    uvs: np.ndarray,
    raster: Raster,
    *,
    rings: int,
    samples: int = 1,
    crease_angle: float = 60.0,
    threads: int = 2,
) -> SeamSamples:
    """The seam-aware gutter (../docs/method.md): samples for the gutter
    texels within ``rings`` texels (Chebyshev: the ``2 rings + 1`` window) of
    a chart, on the surface's continuation across the chart's border.

    For each chart-border edge of a face, the face across it on the welded
    surface is unfolded into the chart's UV plane about the shared edge
    (:func:`toonbake.geometry.unfold_across`), then the fan of faces about
    each end of the edge, and rasterised like chart triangles into the ring
    texels that belong to that chart (:func:`toonbake.conventions.ring_owners`:
    a gutter between two charts is split between them), and into the chart's
    own partly covered texels, at their sub-sample points outside it. The
    samples lie on the real neighbour triangles, with barycentrics there, so
    rays are cast from them as from any sample. Ring texels no unfolded
    triangle reaches (open boundaries, triangles smaller than the ring, the
    sliver a fan about a curved vertex leaves open) get no sample and are
    padded as before.
    """
    from toonbake import geometry

    height, width = raster.height, raster.width
    empty = SeamSamples.none(height, width)
    if rings < 1 or not raster.covered.any():
        return empty
    faces = np.asarray(faces, dtype=np.int64)
    border = geometry.boundary_edges(faces)
    _, welded = geometry.weld(vertices)
    across = geometry.edge_neighbours(vertices, faces, welded)
    chart = chart_labels(faces)
    face, edge = np.nonzero(border & (across >= 0))
    if not len(face):
        return empty
    # First the faces across the charts' borders; then, around each end of
    # a border edge, the fan of faces about that vertex, unfolded on one by
    # one, which fills the wedge outside a chart's corner (up to the angle
    # the surface's curvature leaves open there). A face is unfolded for a
    # chart once (the first way it is reached).
    wf = welded[faces]
    uv_list, tri_list, corner_list, owner_list, root_list = [], [], [], [], []
    corner_uv = uvs[faces[face]]
    owner_chart = chart[face]
    root = face  # the chart's face each unfolding started from
    pivot = None  # the welded vertex a fan turns about (none for the first step)
    seen = set()
    for _ in range(_FAN_STEPS + 1):
        other = across[face, edge]
        uv, corners, ok = geometry.unfold_across(vertices, faces, corner_uv, face, edge, other, welded)
        ok &= (other >= 0) & (chart[np.maximum(other, 0)] != owner_chart)  # the chart's own faces are there already
        key = owner_chart * len(faces) + other
        # The first *valid* unfolding of each (chart, face) pair.
        valid = np.flatnonzero(ok)
        first = np.zeros(len(key), dtype=bool)
        first[valid[np.unique(key[valid], return_index=True)[1]]] = True
        ok &= first & ~np.isin(key, np.fromiter(seen, np.int64, len(seen)))
        seen.update(key[ok].tolist())
        uv, corners, other, owner_chart, root = uv[ok], corners[ok], other[ok], owner_chart[ok], root[ok]
        if not len(other):
            break
        (
            uv_list.append(uv),
            corner_list.append(corners),
            tri_list.append(other),
            owner_list.append(owner_chart),
            root_list.append(root),
        )
        rows = np.arange(len(other))
        own_uv = np.empty((len(other), 3, 2))
        for j in range(3):
            own_uv[rows, corners[:, j]] = uv[:, j]
        far = corners[:, 2]
        if pivot is None:  # both ends of the border edge start a fan
            pivot_corner = np.concatenate([corners[:, 0], corners[:, 1]])
            other, far, own_uv, owner_chart, root = (
                np.concatenate([a, a]) for a in (other, far, own_uv, owner_chart, root)
            )
        else:
            pivot_corner = np.argmax(wf[other] == pivot[ok][:, None], axis=1)
        pivot = wf[other, pivot_corner]
        # The face's edge joining the pivot and the far corner.
        edge = np.where((pivot_corner + 1) % 3 == far, pivot_corner, far)
        face, corner_uv = other, own_uv
    if not uv_list:  # no border face has an unfoldable neighbour
        return empty
    uv = np.concatenate(uv_list)
    corners = np.concatenate(corner_list)
    other = np.concatenate(tri_list)
    owner_chart = np.concatenate(owner_list)
    fn = geometry.face_normals(vertices, faces)
    fn /= np.maximum(np.linalg.norm(fn, axis=1), 1e-300)[:, None]
    root = np.concatenate(root_list)
    crease = np.einsum("ij,ij->i", fn[root], fn[other]) < np.cos(np.radians(crease_angle))

    covered = raster.covered
    ring = square_dilate(covered, rings)
    ring &= ~covered
    label = np.zeros(covered.size, dtype=np.int32)
    points = np.zeros(covered.size, dtype=np.int32)
    # Chart texels the chart only partly covers (fewer true sub-sample
    # points than the stencil's) take the points outside it from the
    # continuation too, so every texel is sampled where the stencil assumes
    # it is, not pulled to the chart's side.
    kernels.sample_labels(raster.texel, raster.triangle, raster.sample_id, chart.astype(np.int32), label, points)
    label = label.reshape(height, width)
    # Each ring texel belongs to the chart nearest it (the rule shade's
    # stencil uses too); labels here are chart + 1, 0 for none.
    owner = np.empty(covered.size, np.int32)
    kernels.seam_owners(
        ring.reshape(-1),
        ring_owners(label, ring).reshape(-1),
        covered.reshape(-1),
        points,
        len(sample_offsets(samples)),
        label.reshape(-1),
        owner,
    )
    del points
    owner = owner.reshape(height, width)
    # Edge 0 of an unfolded triangle is the edge it was unfolded across: the
    # chart's border for the first step (its samples move onto the
    # neighbour's side, as border samples do), an edge inside the fan after
    # (a fiftieth of a texel's bias there, harmless).
    rim = np.zeros((len(uv), 3), dtype=bool)
    rim[:, 0] = True
    seams = rasterize(uv, width, height, samples=samples, border=rim, threads=threads, owners=(owner_chart, owner))
    own_fill = own_chart_fill(ring, owner, label, seams.texel, rings)
    del label
    bary = np.empty_like(seams.bary)
    # Barycentrics over the unfolded corners -> over the neighbour's own corners.
    rows = np.arange(len(seams.triangle))
    for j in range(3):
        bary[rows, corners[seams.triangle, j]] = seams.bary[:, j]
    # Where each sample sits in the chart's UV plane, in its root face's frame.
    inst = seams.triangle
    point = np.einsum("nk,nkj->nj", seams.bary.astype(np.float64), uv[inst])
    root_bary = _barycentric(uvs[faces[root[inst]]], point).astype(np.float32)
    return SeamSamples(
        seams.texel,
        other[inst].astype(np.int32),
        bary,
        ring,
        seams.sample_id,
        crease[inst],
        root[inst].astype(np.int32),
        root_bary,
        own_fill,
    )


def own_chart_fill(ring, owner, label, reached_texels, rings: int):
    """The ring texels no seam sample reached (a fan too small for the ring,
    the tip of a texel-thin chart) with the nearest texel of the chart they
    belong to: ``(targets, sources)`` (n,) int64 flat. Padded from the
    nearest known texel of any chart instead, such a texel can take a
    neighbouring chart's seam ring across a narrow gutter, and the stencil
    of its own ring (which counts it as its chart's) then draws a speck of
    line there. ring (H, W) bool; owner (H, W) int32, a ring texel's chart
    (-1: none); label (H, W) int32, a chart texel's chart + 1 (0: none);
    reached_texels the seam samples' texels. Nearest in the Euclidean
    distance, ties in (dy, dx) order; the chart is within ``rings``
    (Chebyshev) of every texel it owns, so the square window is enough."""
    width = ring.shape[1]
    flat_ring = ring.reshape(-1)
    reached = np.zeros(flat_ring.size, dtype=bool)
    reached[reached_texels] = True
    owner = owner.reshape(-1)
    targets = np.flatnonzero(flat_ring & ~reached & (owner >= 0))
    sources = np.full(len(targets), -1, dtype=np.int64)
    if len(targets):
        d = np.arange(-rings, rings + 1)
        dy, dx = (a.reshape(-1) for a in np.meshgrid(d, d, indexing="ij"))
        order = np.lexsort((dx, dy, dy * dy + dx * dx))[1:]  # nearest first, not the texel itself
        offsets = np.ascontiguousarray(np.stack([dy[order], dx[order]], axis=1), dtype=np.int64)
        kernels.own_chart_sources(targets, owner, label.reshape(-1), flat_ring, reached, width, offsets, sources)
    keep = sources >= 0
    return targets[keep], sources[keep]


def line_mask(segments: np.ndarray, width: int, height: int, *, line_width: float, chunk: int = 1 << 20) -> np.ndarray:
    """(H, W) float32 anti-aliased lines along UV segments ``segments``
    (N, 2, 2): a texel at distance d (texels, from its centre) to the
    nearest segment gets ``clamp(line_width / 2 + 0.5 - d, 0, 1)``."""
    p = uv_to_pixel(np.asarray(segments, dtype=np.float64), width, height)
    out = np.zeros(width * height, np.float32)
    reach = line_width / 2 + 0.5
    lo = np.floor(p.min(axis=1) - reach).astype(np.int64)
    hi = np.ceil(p.max(axis=1) + reach).astype(np.int64)
    lo = np.clip(lo, 0, [width - 1, height - 1])
    hi = np.clip(hi, 0, [width, height])
    nx, ny = np.maximum(hi - lo, 0).T
    count = nx * ny
    start = 0
    # Every texel of each segment's grown bounding box, in chunks of texels.
    while start < len(p):
        stop = start + max(1, int(np.searchsorted(np.cumsum(count[start:]), chunk)))
        s = np.repeat(np.arange(start, stop), count[start:stop])
        k = np.arange(len(s)) - np.repeat(np.cumsum(count[start:stop]) - count[start:stop], count[start:stop])
        x = lo[s, 0] + k % nx[s]
        y = lo[s, 1] + k // nx[s]
        a, b = p[s, 0], p[s, 1]
        ab = b - a
        q = np.stack([x + 0.5, y + 0.5], axis=1) - a
        t = np.clip(np.einsum("ij,ij->i", q, ab) / np.maximum(np.einsum("ij,ij->i", ab, ab), 1e-300), 0.0, 1.0)
        d = np.hypot(*(q - t[:, None] * ab).T)
        value = np.clip(reach - d, 0.0, 1.0).astype(np.float32)
        np.maximum.at(out, y * width + x, value)
        start = stop
    return out.reshape(height, width)
