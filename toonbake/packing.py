"""Packing UV charts onto one square map: toonbake's own packer (pure
numpy/scipy), used for merged charts (``--charts auto``).

Merged charts are few, large and ragged; xatlas's packer places them by
random trials and leaves wide gaps. Here each chart is turned to its
minimum-area bounding rectangle (rotating calipers on its convex hull),
rasterised conservatively (every texel its triangles touch) and placed
largest first on an occupancy bitmap, at whichever of 0/90/180/270 degrees
and free position keeps the packed square smallest (then the chart's far
corner nearest the origin), so small charts nest in the concavities of
large ones. Charts are turned, never mirrored: a mirror would flip the
tangent frame. Placed charts occupy their mask dilated by the gutter (a
square of side 2*gutter+1), so between two charts' texels lie at least
``gutter`` free ones. The search is a compiled scan (:mod:`toonbake.jit`)
that skips each occupied run at once (an FFT cross-correlation of the
occupancy and the mask gives the same positions, 2-3x slower). The scale
(texels per mesh unit) is the largest at which everything fits, found by
bisection on a coarse bitmap, then refined on a finer one, whose layout is
scaled to reach the map's edges (its gutter widened so that it still holds
on the map); maps up to :data:`EXACT_GRID` are then packed once more on
their own grid, with the padding itself as the gutter, starting from the
fine layout's stretch and then scaled along u and v apart towards the
map's edges (the slack axis at most ``max_stretch`` more).

Conventions: a mask's ``[i, j]`` is the texel ``x in [i, i+1), y in [j,
j+1)`` (axis 0 is u); texel coordinates have their origin at the map's
corner where u = v = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from toonbake.jit import kernel

#: Bitmap sides the scale is searched at, coarse then fine (capped at the
#: map's resolution): a scan's cost grows with the bitmap's area.
SEARCH_GRID = 256
FINE_GRID = 512
#: Bisection steps on the coarse bitmap; refinement tries on the fine one.
SEARCH_STEPS = 7
#: Placement rules (:func:`_cost`) tried on the fine bitmap, the better
#: layout kept: which packs tighter varies by mesh (homer at 6000 faces
#: 0.641 / 0.651 coverage, spot 0.682 / 0.665).
RULES = (1, 0)
FINE_STEPS = 4
#: Maps up to this size are packed a last time on their own grid
#: (EXACT_STEPS tries per placement rule; see :func:`pack_charts`: a miss
#: goes halfway back to the last fit, whose next try is then often the
#: best, so one more than the 3 of uniform steps).
EXACT_GRID = 1024
EXACT_STEPS = 4
#: Whether independent trials (the fine bitmap's rules, the map grid's
#: rules) run side by side in forked processes; the layout is the same.
PARALLEL = True


@dataclass(frozen=True)
class Packed:
    """A packing.

    uvs : (n, 2) float64 in [0, 1], every UV vertex's packed position
    texels_per_unit : texels of the ``resolution`` map per mesh unit (the
        geometric mean of u and v where the slack axis was stretched)
    coverage : the charts' area over the map's
    """

    uvs: np.ndarray
    texels_per_unit: float
    coverage: float


def chart_labels(faces: np.ndarray, n: int) -> np.ndarray:
    """(n,) int64 chart of each of the n UV vertices (vertices joined by
    faces), numbered by each chart's lowest vertex."""
    from toonbake.kernels import node_components

    a = np.ascontiguousarray(faces.reshape(-1), dtype=np.int64)
    b = np.ascontiguousarray(np.roll(faces, -1, axis=1).reshape(-1), dtype=np.int64)
    labels = np.empty(n, dtype=np.int64)
    node_components(a, b, labels)
    return labels


def min_area_angle(points: np.ndarray) -> float:
    """The angle (radians) to turn ``points`` (k, 2) by so that their
    minimum-area bounding rectangle is axis-aligned: one of the convex
    hull's edge directions (rotating calipers), the first on a tie; 0 for
    fewer than 3 points or collinear ones."""
    from scipy.spatial import ConvexHull, QhullError

    if len(points) < 3:
        return 0.0
    try:
        hull = points[ConvexHull(points).vertices]
    except QhullError:
        return 0.0
    edge = np.roll(hull, -1, axis=0) - hull
    theta = np.arctan2(edge[:, 1], edge[:, 0])
    c, s = np.cos(theta), np.sin(theta)
    # Hull points in each edge's frame: x along the edge, y across it.
    x = c[:, None] * hull[None, :, 0] + s[:, None] * hull[None, :, 1]
    y = -s[:, None] * hull[None, :, 0] + c[:, None] * hull[None, :, 1]
    area = np.ptp(x, axis=1) * np.ptp(y, axis=1)
    return float(-theta[int(np.argmin(area))])


def rotate(points: np.ndarray, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return points @ np.array([[c, s], [-s, c]])


def touched(triangles: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(W, H) bool: the texels whose (half-open) square meets one of
    ``triangles`` (T, 3, 2) float64 in texel coordinates (conservative
    rasterisation)."""
    mask = np.zeros(shape, dtype=np.bool_)
    _touch(np.ascontiguousarray(triangles, dtype=np.float64), mask)
    return mask


@kernel
def _touch(triangles, mask):
    """Separating axes: each triangle's box, then its edges' normals (the
    square's farthest corner along each inward normal must not lie outside
    the edge). Either winding; a degenerate face touches what its segment
    does."""
    w, h = mask.shape
    for t in range(triangles.shape[0]):
        tri = triangles[t]
        e1x, e1y = tri[1, 0] - tri[0, 0], tri[1, 1] - tri[0, 1]
        e2x, e2y = tri[2, 0] - tri[0, 0], tri[2, 1] - tri[0, 1]
        sign = -1.0 if e1x * e2y - e1y * e2x < 0 else 1.0
        i0 = max(0, int(np.floor(min(tri[0, 0], tri[1, 0], tri[2, 0]))))
        i1 = min(w - 1, int(np.floor(max(tri[0, 0], tri[1, 0], tri[2, 0]))))
        j0 = max(0, int(np.floor(min(tri[0, 1], tri[1, 1], tri[2, 1]))))
        j1 = min(h - 1, int(np.floor(max(tri[0, 1], tri[1, 1], tri[2, 1]))))
        for i in range(i0, i1 + 1):
            for j in range(j0, j1 + 1):
                inside = True
                for e in range(3):
                    px, py = tri[e, 0], tri[e, 1]
                    nx = (py - tri[(e + 1) % 3, 1]) * sign
                    ny = (tri[(e + 1) % 3, 0] - px) * sign
                    half = 0.5 * (abs(nx) + abs(ny))
                    if nx * (i + 0.5 - px) + ny * (j + 0.5 - py) + half < -1e-9 * half:
                        inside = False
                        break
                if inside:
                    mask[i, j] = True


def _dilate(mask: np.ndarray, gutter: int) -> np.ndarray:
    """``mask`` grown by ``gutter`` texels on every side (square element),
    in a frame ``gutter`` texels larger on each side."""
    from scipy.ndimage import maximum_filter

    out = np.zeros((mask.shape[0] + 2 * gutter, mask.shape[1] + 2 * gutter), dtype=bool)
    out[gutter : gutter + mask.shape[0], gutter : gutter + mask.shape[1]] = mask
    return maximum_filter(out, size=2 * gutter + 1, mode="constant") if gutter else out


class _Charts:
    """The charts of a UV mesh in their canonical pose: turned to the
    minimum-area rectangle, corner at the origin, at the surface's scale."""

    def __init__(self, uv: np.ndarray, faces: np.ndarray):
        label = chart_labels(faces, len(uv))
        self.count = int(label.max()) + 1
        face_chart = label[faces[:, 0]]
        self.vertices = [np.flatnonzero(label == c) for c in range(self.count)]
        self.pose = np.empty_like(uv)
        self.faces = []
        area = np.zeros(self.count)
        for c, members in enumerate(self.vertices):
            local = np.full(len(uv), -1, dtype=np.int64)
            local[members] = np.arange(len(members))
            f = local[faces[face_chart == c]]
            p = rotate(uv[members], min_area_angle(uv[members]))
            self.pose[members] = p - p.min(axis=0)
            e1, e2 = p[f[:, 1]] - p[f[:, 0]], p[f[:, 2]] - p[f[:, 0]]
            area[c] = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]).sum()
            self.faces.append(f)
        self.area = area
        # Largest first (the first chart on a tie).
        # Largest area first (the first chart on a tie); measured against
        # the largest box or the longest side first: 1-4 points more
        # coverage on the scans.
        self.order = np.argsort(-area, kind="stable")


@kernel
def _cost(x, y, w, h, ex, ey, grid, rule):
    """A position's cost: the packed square's side, then (``rule`` 1) the
    chart's far corner's max(x + w, y + h), then x + y; it grows with x and
    with y."""
    square = max(max(ex, x + w), max(ey, y + h))
    if rule == 2:
        return (square * grid + y) * grid + x
    corner = max(x + w, y + h) if rule == 1 else 0
    return (square * 2 * grid + corner) * 2 * grid + x + y


@kernel
def _best_position(run, free, spans, w, h, ex, ey, bound, rule):
    """The free position of a mask (its box w x h, its texels the column
    spans ``spans`` (k, 3) int64: column, first row, length) with the lowest
    :func:`_cost` (the first in x-major order on a tie), if below
    ``bound``: (cost, x, y), or (bound, -1, -1). ``run`` and ``free`` (G, G)
    int32 are the occupancy as the length of the occupied (``run``) or free
    (``free``) run starting at each texel upwards, so a span is tested with
    two reads instead of one per texel. The cost grows with x and with y, so
    a column's scan stops at its first free position or at one no better
    than the best so far; a position refused at an occupied texel moves up
    until the span is past that texel's run (every position in between
    collides there too)."""
    grid = run.shape[0]
    best, bx, by = bound, -1, -1
    for x in range(grid - w + 1):
        if _cost(x, 0, w, h, ex, ey, grid, rule) >= best:
            break
        y = 0
        while y <= grid - h:
            cost = _cost(x, y, w, h, ex, ey, grid, rule)
            if cost >= best:
                break
            skip = 0
            for s in range(spans.shape[0]):
                c, r = x + spans[s, 0], y + spans[s, 1]
                skip = run[c, r]
                if skip:
                    break
                f = free[c, r]
                if f < spans[s, 2]:
                    # Occupied at r + f, inside the span: move the span's
                    # start past that run.
                    skip = f + run[c, r + f]
                    break
            if skip == 0:
                best, bx, by = cost, x, y
                break
            y += skip
    return best, bx, by


@kernel
def _runs(occupied, run, free, x0, x1):
    """``run`` and ``free`` of the columns x0 <= x < x1 from ``occupied``
    (see :func:`_best_position`)."""
    h = occupied.shape[1]
    for x in range(x0, x1):
        r = 0
        f = 0
        for y in range(h - 1, -1, -1):
            if occupied[x, y]:
                r, f = r + 1, 0
            else:
                r, f = 0, f + 1
            run[x, y] = r
            free[x, y] = f


def _spans(mask: np.ndarray) -> np.ndarray:
    """(k, 3) int64 the mask's texels as runs along axis 1: column, first
    row, length (column by column, upwards)."""
    mask = np.ascontiguousarray(mask, dtype=np.bool_)
    spans = np.empty((_count_spans(mask), 3), dtype=np.int64)
    _fill_spans(mask, spans)
    return spans


@kernel
def _count_spans(mask):
    n = 0
    for i in range(mask.shape[0]):
        for j in range(mask.shape[1]):
            if mask[i, j] and (j == 0 or not mask[i, j - 1]):
                n += 1
    return n


@kernel
def _fill_spans(mask, spans):
    n = 0
    for i in range(mask.shape[0]):
        for j in range(mask.shape[1]):
            if mask[i, j]:
                if j == 0 or not mask[i, j - 1]:
                    spans[n, 0], spans[n, 1], spans[n, 2] = i, j, 0
                    n += 1
                spans[n - 1, 2] += 1


def _place(charts: _Charts, scale: float, grid: int, gutter: int, margin: int, rule: int = 1, aspect=None):
    """Pack every chart at ``scale`` texels per unit on a ``grid`` square
    bitmap (``aspect`` (2,): the map's u and v scaled by these besides,
    after the chart's turn); None if one does not fit, else each chart's
    vertices in texel coordinates (chart: (k, 2) float64) and the packed
    extent (x, y)."""
    occupied = np.zeros((grid, grid), dtype=np.bool_)
    occupied[:margin], occupied[grid - margin :] = True, True
    occupied[:, :margin], occupied[:, grid - margin :] = True, True
    run = np.zeros((grid, grid), dtype=np.int32)
    free = np.zeros((grid, grid), dtype=np.int32)
    _runs(occupied, run, free, 0, grid)
    extent = np.array([margin, margin])
    placement = {}
    never = np.iinfo(np.int64).max
    for c in charts.order.tolist():
        poses = _poses(charts.pose[charts.vertices[c]] * scale, charts.faces[c], aspect)
        if poses is None or min(max(m.shape) for _, m, _ in poses) > grid - 2 * margin:
            return None
        best = (never, -1, -1, 0)
        for turns, (_, m, spans) in enumerate(poses):
            cost, x, y = _best_position(run, free, spans, m.shape[0], m.shape[1], extent[0], extent[1], best[0], rule)
            if x >= 0:
                best = (cost, x, y, turns)
        _, x, y, turns = best
        if x < 0:
            return None
        p, m, _ = poses[turns]
        grown = _dilate(m, gutter)
        x0, y0 = x - gutter, y - gutter
        sx, sy = max(0, -x0), max(0, -y0)
        ex, ey = min(grown.shape[0], grid - x0), min(grown.shape[1], grid - y0)
        occupied[x0 + sx : x0 + ex, y0 + sy : y0 + ey] |= grown[sx:ex, sy:ey]
        _runs(occupied, run, free, x0 + sx, x0 + ex)
        extent = np.maximum(extent, [x + m.shape[0], y + m.shape[1]])
        placement[c] = p + [x, y]
    return placement, extent


def _poses(p: np.ndarray, faces: np.ndarray, aspect):
    """A chart's four turns: (points (k, 2) in its box, mask, spans) each,
    the points centred in the box (no vertex on its edge)."""

    def boxed(q):
        q = q - q.min(axis=0)
        reach = q.max(axis=0)
        size = np.floor(reach).astype(np.int64) + 1
        return q + 0.5 * (size - reach), size

    if aspect is not None:
        out = []
        for turns in range(4):
            q = p.copy()
            for _ in range(turns):
                q = np.stack([-q[:, 1], q[:, 0]], axis=1)
            q, size = boxed(q * aspect)
            mask = touched(q[faces], (int(size[0]), int(size[1])))
            out.append((q, mask, _spans(mask)))
        return out
    # Without an aspect the turns are exact quarter turns of one mask.
    p, size = boxed(p)
    mask = touched(p[faces], (int(size[0]), int(size[1])))
    out = []
    for turns in range(4):
        turned = np.rot90(mask, turns)
        out.append((p, turned, _spans(turned)))
        # A quarter turn anticlockwise inside the box, as np.rot90 turns
        # the mask: (x, y) -> (H - y, x), the box now H x W.
        p = np.stack([size[1] - p[:, 1], p[:, 0]], axis=1)
        size = size[::-1]
    return out


def _side_by_side(fn, items) -> list:
    """``[fn(x) for x in items]``, the items in forked processes at once
    (:func:`toonbake.forks.forked_map`): the packer's independent
    trials are a scan each, seconds on the map's own grid, while the
    unwrap's caller waits."""
    from toonbake.forks import forked_map

    return forked_map(fn, items) if PARALLEL else [fn(x) for x in items]


def pack_charts(
    uv: np.ndarray,
    faces: np.ndarray,
    *,
    resolution: int,
    padding: int,
    max_stretch: float = 1.2,
    search_grid: int | None = None,
    fine_grid: int | None = None,
) -> Packed | None:
    """Pack the charts of a UV mesh onto a ``resolution``-square map with
    ``padding`` free texels between charts.

    uv : (n, 2) float64 charts at the surface's scale (mesh units); faces
    (F, 3) int64 into uv; a chart is a set of vertices joined by faces.
    The packed square is scaled to reach the map's far edges (uniformly,
    then its slack axis stretched by at most ``max_stretch``). Returns None
    when the charts fit at no scale."""
    uv = np.asarray(uv, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    search_grid = SEARCH_GRID if search_grid is None else search_grid
    fine_grid = FINE_GRID if fine_grid is None else fine_grid
    charts = _Charts(uv, faces)
    total = float(charts.area.sum())
    if not total > 0:
        return None

    def attempt(scale, grid, fill, rule=RULES[0], aspect=None):
        if not fill:
            # On the map itself: its conservative texels are the bitmap's,
            # so the gutter is the padding, and the layout stays on the
            # texel grid (not scaled to the edges, which would move charts
            # across texel borders).
            gutter = padding
        else:
            # Charts whose bitmap texels are g apart are at least g bitmap
            # texels apart, also once scaled up; but their texels on a map
            # k times finer can be as close as g*k - 2 free ones (either
            # chart may touch one more at its edge): g*k > padding + 1.
            gutter = int((padding + 1) * grid // resolution) + 1
        margin = (gutter + 1) // 2
        placed = _place(charts, scale, grid, gutter, margin, rule, aspect)
        if placed is None:
            return None
        placement, extent = placed
        stretch = np.ones(2)
        if fill:
            # Scale up to the far edges: gaps only widen.
            stretch = (
                (grid - margin)
                / float(extent.max())
                * np.clip(extent.max() / extent.astype(np.float64), 1.0, max_stretch)
            )
        effective = scale * float(np.sqrt(stretch.prod() * (1.0 if aspect is None else np.prod(aspect))))
        return effective * resolution / grid, (placement, grid, stretch), scale, rule

    def search(grid, fill, lo, hi, steps, best, rule=RULES[0], aspect=None):
        """Bisection of the scale in [lo, hi]: the largest fit seen (fits
        are not monotonic in the scale), or ``best`` if none is larger."""
        for _ in range(steps):
            mid = 0.5 * (lo + hi)
            found = attempt(mid, grid, fill, rule, aspect)
            if found is None:
                hi = mid
            else:
                lo = mid
                if best is None or found[0] > best[0]:
                    best = found
        return best

    # On the map's own grid both layouts are tried: on the texel grid with
    # the padding as gutter, or scaled to the edges with a wider one (on
    # small maps either can win).
    coarse = min(search_grid, resolution)
    fine = min(fine_grid, resolution)
    # Coarse: bisection between a scale that fills the map completely
    # (never fits) and a fraction of it, for a first estimate; lower down
    # if nothing fits there.
    top = np.sqrt(coarse * coarse / total)
    best = None
    for fill in (True, False) if fine == coarse == resolution else (True,):
        best = search(coarse, fill, 0.3 * top, top, SEARCH_STEPS, best)
    for scale in 0.3 * top * 0.5 ** np.arange(1, 8):
        if best is not None:
            break
        best = attempt(scale, coarse, True)
    if best is None:
        return None
    # Fine: bisection about the coarse estimate on the finer bitmap, whose
    # layout is the one returned.
    if fine > coarse:
        start = best[2] * fine / coarse
        coarse_best, best = best, None
        exact = fine < resolution <= EXACT_GRID

        def refine(trial):
            fill, rule = trial
            found = search(fine, fill, 0.9 * start, 1.15 * start, FINE_STEPS, None, rule)
            return found or search(fine, fill, 0.5 * start, 0.9 * start, FINE_STEPS, None, rule)

        # With a last pass on the map's grid (which tries every rule), the
        # fine layout gives it its start: one rule is enough.
        trials = [
            (fill, rule)
            for fill in ((True, False) if fine == resolution else (True,))
            for rule in (RULES[:1] if exact else RULES)
        ]
        # The trials are independent: side by side (forked), the best
        # then picked in their order, as one after the other would.
        for found in _side_by_side(refine, trials):
            if found is not None and (best is None or found[0] > best[0]):
                best = found
        best = best or coarse_best
    if fine < resolution <= EXACT_GRID:
        # Again on the map's own grid, the charts already stretched as the
        # fine layout was: the gutter is then the padding itself, not the
        # fine bitmap's safe one (homer: +2 points of coverage).
        _, (_, grid, stretch), scale, _ = best
        aspect = stretch / stretch.min()
        start = scale * stretch.min() * resolution / grid

        def steps(rule):
            """The fits of one rule's tries, in order."""
            # Secant-like steps, u and v apart: after a fit, the scales
            # (texels per unit along u and v) that would have reached each
            # edge, the larger at most max_stretch times the smaller; after
            # a miss, halfway back to the last fit (a little less before
            # one). One chart can span the map (homer at 600 faces: its
            # longest chart is the map's width at the scale that fits), so
            # that u cannot grow while v still has room: scaling both
            # alike, from the fine layout's stretch, left that room empty
            # (homer: 0.620 -> 0.627 of the map in chart area, 0.635 ->
            # 0.642 of its texels covered).
            fits, target, last = [], start * aspect, None
            for _ in range(EXACT_STEPS):
                scale = float(target.min())
                found = attempt(scale, resolution, False, rule, target / scale)
                if found is None:
                    target = target * 0.985 if last is None else 0.5 * (last + target)
                    continue
                fits.append(found)
                reach = np.max([p.max(axis=0) for p in found[1][0].values()], axis=0)
                last, target = target, target * (resolution - (padding + 1) // 2) / reach
                target = np.minimum(target, target.min() * max_stretch)
            return fits

        # Each rule's steps depend on its own fits only: side by side, the
        # best then picked in order, as one rule after the other would.
        for fits in _side_by_side(steps, list(RULES)):
            for found in fits:
                if found[0] > best[0]:
                    best = found
    tpu, (placement, grid, stretch), _, _ = best
    texel = np.empty_like(uv)
    for c, p in placement.items():
        texel[charts.vertices[c]] = p
    return Packed(
        uvs=texel * stretch / grid, texels_per_unit=float(tpu), coverage=float(total * tpu * tpu / resolution**2)
    )
