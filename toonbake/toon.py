"""The toon equations every shading stage shares: the paper's cartoon
shading of a normal map (../docs/method.md, eqs. 1-5) and the toon controls
on top of it, as pure array functions. :mod:`toonbake.shade` (an atlas),
:mod:`toonbake.sweep` (a light sweep), :mod:`toonbake.preview` (a rendered
view) and :mod:`toonbake.live` (the GLSL program's inputs) are stages over
this module; none of them imports another.


Per texel X with the 8 neighbours of its 3x3 window, on the *encoded* normal
values (in [0, 1], as the fragment program samples them)::

    L_c = (8 X_c - A_c - ... - H_c) / 3       c in R, G, B         (1)
    M   = max(L_R, L_G, L_B) / 3              (signed max)         (2)
    C   = ShadeRamp(t),  t = clamp(N.L, 0, 1) (or (1 + N.L) / 2)   (3)
    W   = EdgeRamp(clamp(1 - M, 0, 1))                             (4)
    C'  = C x W,  alpha = the normal map's alpha                   (5)

with N = normalize(2 RGB - 1) and neighbours beyond the image border
repeating the edge texel. That is the default, literally. On top of it:

Edge step (method.md, "On an atlas and at any map size")
    ``edge_step=S`` puts the 8 neighbours at +-S texels in x and y (the
    corners at (+-S, +-S)), sampled bilinearly when S is fractional (texel
    centres, indices clamped to the image as above), so the stencil spans
    the same stretch of surface at every map size: ``"auto"`` is
    ``max(1, N / 1024)``. S = 1 is eq. 1 literally, bit for bit. Bilinear
    sampling and the 3x3 window are both separable, so the window sum is a
    3-tap sum down the rows, then along them: the cost does not grow with S.

Which texels the stencil sees
    A texel is *covered* where alpha > 0 and *degenerate* where its normal is
    missing (non-finite, or shorter than 0.5 before normalising: a zero
    normal, 0.5 grey, even after 8- or 16-bit quantisation).

    * ``silhouette=False`` (an atlas: alpha is chart coverage; gutters are
      padded with alpha 0): the stencil only sees covered, non-degenerate
      neighbours; the others count as copies of X (as the image border
      does), so chart borders draw no outline.
    * ``seam_rings=R > 0`` (an atlas whose bake wrote seam-aware gutters,
      header attribute ``toonbake:seam_rings``): the alpha-0 texels within
      Chebyshev distance R of a covered texel (the *ring*) hold the surface
      continued across the chart's border, so they count as covered for the
      stencil: a smooth seam draws no line, a crease draws one on both sides
      of the border, and the ring texels get lines themselves (an engine's
      bilinear lookup at a chart border then reads consistent toon colours).
      Texels beyond the ring are still copies of X and draw no line.
    * ``silhouette=True`` (a billboard: alpha is the object's silhouette):
      a texel with alpha 0 is background and counts as encoded 0 (what a
      fragment program samples from a cleared render target), so the
      silhouette is outlined, as in the paper. Degenerate covered texels
      count as copies of X. Seam rings do not apply.

    With bilinear taps (fractional S) each of a tap's texels is replaced
    on its own (by X, or by 0 for background), with its bilinear weight.
    Texels that are themselves degenerate (or, for an atlas, outside the
    charts and their rings) get M = 0. Degenerate texels get N = 0, so
    N.L = 0: they take the ramp's colour at t(0) (the shadow of the clamp
    mapping), never NaN. Alpha is clamped to [0, 1], NaN alpha is 0. On a
    map that is fully covered with no degenerate texel both rules are the
    literal equations.

Extra lines
    A curvature map (``curvature``: ``|2 c - 1| > threshold``, weight 0) and
    a line mask (``line_mask`` in [0, 1], 1 = line: weight ``min(W, 1 -
    mask)``, so anti-aliased masks stay anti-aliased) join the edge set on
    the texels that can have lines (covered, plus the ring), before the
    edge width and colour, so both apply to them.

Despeckle
    ``despeckle=True`` removes the stencil's line texels (W < 0.5) that have
    no other line texel among their 8 neighbours at the step (at +-S; both
    texels of a fractional tap), which is what a one-texel speckle at
    S = 1 becomes at S. It is off by default: it changes the equations'
    result, so it is never applied silently. Curvature and mask lines are
    drawn as given (a thin mask line at S > 1 is no speckle).

Merged lines
    ``merge_lines=True`` (:func:`merged_lines`) fills a texel that has a
    line texel within one step on both of its sides (along a row, a column
    or a diagonal: within k = 1 .. round(S) texels) with the lighter of the
    two sides' weights, so the doubled lines a thin groove or rim draws (one
    on each of its walls) merge into one, and a dashed line's gaps of up to
    two steps close. Off by default, for the same reason as despeckle;
    applied after it.

Edge width (the paper's Fig. 5)
    ``edge_width=K > 0`` grows the edge set (texels with W < 0.5) by K steps
    (K S texels) with an anti-aliased falloff one step wide: a texel at
    Euclidean distance d (texels) from the nearest edge texel (whose weight
    is W_e) gets ``min(W, W_e + (1 - W_e) clamp((d - K S) / S, 0, 1))``.
    Growth never crosses from one chart (or billboard island: an
    8-connected component of the coverage) into another; a ring texel
    belongs to the chart nearest it, so lines on both sides of a seam grow
    into their own chart and its ring. It grows lines, not the stencil, so
    smooth bumps stay clean at any width (sampling the stencil at offset K
    would multiply their response by K^2). ``edge_width=0`` is the stencil.

Edge colour
    ``C' = C W + E (1 - W)``: with E black (the default) that is eq. 5.

Toon controls (issue 12; the same in ``shade``, ``sweep``, ``preview``
and the GLSL fragment program)
    All colours are display (sRGB-encoded) values, as the ramps are. With N
    the decoded unit normal, lights L_i (unit, object space) of intensity
    I_i > 0 (default 1), V the unit view vector (towards the viewer) and the
    mapping (``clamp`` or ``half``: the ramp's, or ``ndl``):

    1. ramp coordinate: ``t_i = clamp(N.L_i, 0, 1)`` (clamp) or
       ``(1 + N.L_i) / 2`` (half); ``t = clamp(sum_i I_i t_i, 0, 1)``. One
       light of intensity 1 is eq. 3 exactly.
    2. occlusion (``occlusion``: the bake's ``ao`` map a, channel 0,
       clamped to [0, 1], NaN counts as 1): ``t = t a``.
    3. ``C = ShadeRamp(t)`` (nearest or linear as ``filter``), times the
       albedo (``albedo``: RGB display values) where given.
    4. shadow colour (``shadow_color`` S): where every light has
       ``N.L_i <= 0``, ``C = C S``.
    5. specular band (``specular`` T in (0, 1), ``specular_color`` default
       white): where ``max_i N.H_i > T``, ``H_i = normalize(L_i + V)``,
       ``C`` = the specular colour. A light opposite the viewer (L_i = -V:
       no half vector) has no highlight.
    6. rim band (``rim`` W in (0, 1], ``rim_color`` default white): where
       ``N.V < W`` and ``N.V > -1``, ``C`` = the rim colour; after the
       specular band, so the rim wins where both apply.
    7. then the edges as before: ``C' = C W_edge + E (1 - W_edge)``, alpha
       as before.

    Degenerate texels (N = 0) follow the same rules literally: N.L_i = 0
    (in the shadow colour), N.H_i = 0 (no highlight) and N.V = 0 (in the
    rim band whenever a rim is asked for).

    For an atlas the view vector is a fixed option (``view``, default
    ``(0, 0, 1)``, the front view of a y-up map): the highlight and the rim
    are baked into the texture as seen from that one direction, and stay
    where they are when an engine turns the object. ``preview`` takes V per
    fragment from its camera instead. A map the size of the normal map is
    used texel for texel; another size of the same aspect ratio is sampled
    bilinearly at the normal map's texel centres (:func:`texel_map`);
    ``preview`` samples both at each fragment's UV, any size.
    Without any control (one light of intensity 1) :func:`shade_prepared`
    takes the literal path of eqs. 3 and 5, bit for bit.

Colour
    Ramp values are display (sRGB-encoded) values and C' is too: a PNG stores
    it as is; :func:`toonbake.imageio.for_storage` converts it to linear for
    an EXR.

Everything here is pure numpy over float32 ``(H, W, C)`` arrays. Image files
(the normal map, its extra maps, the shaded output with its bit depth and
sRGB tag) are read and written in :mod:`toonbake.imageio`, at the edge. A
sweep computes :func:`prepare` (decode, stencil, edge weight: all that does
not depend on the light) once, then :func:`shade_prepared` per light: a dot
product and a ramp lookup.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import numpy as np

from toonbake.conventions import auto_edge_step, ring_owners
from toonbake.errors import InputError, OptionError
from toonbake.ramps import NDL_MAPPINGS, Ramp, as_ramp, check_filter, sample_position, table_deltas
from toonbake.textures import check_normal_map, plane as _plane, texel_map

#: A normal shorter than this before normalising is missing (a unit normal
#: quantised to 8 bits is still longer than 0.99).
MIN_NORMAL_LENGTH = 0.5

#: Curvature lines where the map's |2 c - 1| exceeds this (see :func:`curvature_lines`).
CURVATURE_THRESHOLD = 0.5


@dataclass(frozen=True, eq=False)
class Prepared:
    """What does not depend on the light, for :func:`shade_prepared`.

    normals : ``(3, H, W)`` float32 planes of unit normals (zero where
        degenerate).
    factor : ``(H, W, 4)`` float32, ``(W_R, W_G, W_B, alpha)``: the frame is
        ``ramp colour (with a 4th channel of 1) * factor (+ offset)``.
    offset : ``(H, W, 4)`` float32 ``(E (1 - W), 0)`` or None (black edges).
    response : ``(H, W)`` float32 M of eq. 2 (None with edges off).
    """

    normals: np.ndarray
    factor: np.ndarray
    offset: np.ndarray | None
    response: np.ndarray | None

    @property
    def shape(self) -> tuple[int, int]:
        return self.normals.shape[1:]


def _bands(height: int, jobs: int | None) -> list[tuple[int, int]]:
    """Row ranges for ``jobs`` threads (a few per thread, to balance)."""
    jobs = max(1, jobs or os.cpu_count() or 1)
    if jobs == 1 or height < 128:
        return [(0, height)]
    step = max(32, -(-height // (4 * jobs)))
    return [(r, min(r + step, height)) for r in range(0, height, step)]


def _run_bands(work, height: int, jobs: int | None) -> None:
    """Call ``work(r0, r1)`` over row bands, in threads: numpy releases the
    GIL inside its loops, so bands of one image run on several cores."""
    bands = _bands(height, jobs)
    if len(bands) == 1:
        work(*bands[0])
        return
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(max_workers=min(len(bands), jobs or os.cpu_count() or 1)) as pool:
        for future in [pool.submit(work, r0, r1) for r0, r1 in bands]:
            future.result()


class _Decoded:
    """Pass 1 over a normal map, band by band: the encoded planes (zeroed
    where the stencil must not see them), unit normal planes, alpha and the
    masks of the module notes. ``ring`` ``(H, W)`` bool: alpha-0 texels the
    stencil sees as covered (seam rings), or None."""

    def __init__(self, pixels: np.ndarray, jobs: int | None, ring: np.ndarray | None = None):
        pixels = check_normal_map(pixels)
        self.ring = ring
        height, width = pixels.shape[:2]
        self.planes = np.empty((3, height, width), np.float32)
        self.normals = np.empty((3, height, width), np.float32)
        self.bad = np.empty((height, width), bool)
        self.alpha = np.empty((height, width), np.float32)
        self.valid = np.empty((height, width), bool)
        _run_bands(lambda r0, r1: self._band(pixels[r0:r1], r0, r1), height, jobs)

    def _band(self, pixels: np.ndarray, r0: int, r1: int) -> None:
        """:func:`toonbake.conventions.decode_normals`, laid out as planes
        (every later pass, and the per-frame dot product, runs over
        contiguous memory), with this module's stricter degenerate test
        (a quantised 0.5 grey is no normal either)."""
        planes, normals, bad = self.planes[:, r0:r1], self.normals[:, r0:r1], self.bad[r0:r1]
        alpha, valid = self.alpha[r0:r1], self.valid[r0:r1]
        for c in range(3):
            planes[c] = pixels[:, :, c]
        if pixels.shape[2] >= 4:
            np.clip(pixels[:, :, 3], 0.0, 1.0, out=alpha)
            alpha[np.isnan(alpha)] = 0.0
        else:
            alpha[...] = 1.0
        np.multiply(planes, np.float32(2.0), out=normals)
        normals -= np.float32(1.0)
        length2 = normals[0] * normals[0]
        length2 += normals[1] * normals[1]
        length2 += normals[2] * normals[2]
        with np.errstate(invalid="ignore"):
            np.less(length2, np.float32(MIN_NORMAL_LENGTH**2), out=bad)
            bad |= ~np.isfinite(length2)
        with np.errstate(divide="ignore", invalid="ignore"):
            scale = np.sqrt(length2, out=length2)
            np.divide(np.float32(1.0), scale, out=scale)
        if bad.any():
            scale[bad] = 0.0
            normals[:, bad] = 0.0  # NaN and inf times 0 are not 0
        normals *= scale
        np.greater(alpha, 0.0, out=valid)
        if self.ring is not None:
            valid |= self.ring[r0:r1]
        valid &= ~bad
        if not valid.all():
            np.copyto(planes, np.float32(0.0), where=~valid)

    def stencil(self, silhouette: bool) -> tuple[np.ndarray | None, np.ndarray | None]:
        """(valid, count) for :func:`_response_band`: (None, None) when every
        texel is valid (the literal equations)."""
        if self.valid.all():
            return None, None
        participates = (self.valid | (self.alpha == 0)) if silhouette else self.valid
        return self.valid, participates.astype(np.float32)


def _rows(plane: np.ndarray, start: int, stop: int) -> np.ndarray:
    """Rows ``start .. stop - 1`` of an ``(H, W)`` plane, clamped to the
    image (a view unless the range crosses the border)."""
    if start >= 0 and stop <= plane.shape[0]:
        return plane[start:stop]
    return plane[np.clip(np.arange(start, stop), 0, plane.shape[0] - 1)]


def _taps(step: float) -> list[tuple[int, np.float32 | None]]:
    """One side of the stencil at ``step`` texels, as (offset, weight)
    pairs: one texel at an integer step (weight None: taken as is), the two
    texels of a bilinear tap at a fractional one."""
    k = int(np.floor(step))
    f = step - k
    return [(k, None)] if f == 0 else [(k, np.float32(1.0 - f)), (k + 1, np.float32(f))]


def _tap(get, taps) -> np.ndarray:
    """Sum of ``get(offset) * weight`` over ``taps`` (a view for one integer tap)."""
    (d, w), *rest = taps
    if w is None:
        return get(d)
    out = get(d) * w
    for d, w in rest:
        out += get(d) * w
    return out


def _box(plane: np.ndarray, r0: int, r1: int, taps) -> np.ndarray:
    """Sums over the 3x3 windows at the step of ``taps`` (:func:`_taps`) of
    rows ``r0 .. r1 - 1`` of an ``(H, W)`` plane, neighbours beyond the
    border clamped: ``(r1 - r0, W)``. Down the rows, then along them; the
    row sums get edge-replicated margins so every column tap is a view."""
    width, pad = plane.shape[1], taps[-1][0]
    v = np.empty((r1 - r0, width + 2 * pad), np.float32)
    core = v[:, pad : pad + width]
    # (up + X) + down, then (left + centre) + right: at step 1 the sums of
    # the literal eq. 1, in the same order, so the same bits.
    np.add(_tap(lambda d: _rows(plane, r0 - d, r1 - d), taps), plane[r0:r1], out=core)
    core += _tap(lambda d: _rows(plane, r0 + d, r1 + d), taps)
    v[:, :pad] = core[:, :1]
    v[:, pad + width :] = core[:, -1:]
    out = _tap(lambda d: v[:, pad - d : pad - d + width], taps) + core
    out += _tap(lambda d: v[:, pad + d : pad + d + width], taps)
    if taps[0][1] is None and pad < width:
        # Where the right tap is clamped the literal sums add (X + right) +
        # left: in that order step 1 keeps its bits there too.
        c = width - pad
        np.add(core[:, c:], core[:, -1:], out=out[:, c:])
        out[:, c:] += v[:, c:width]
    return out


def _response_band(planes, valid, count, taps, r0, r1, out) -> None:
    """M of eqs. 1-2 for rows ``r0 .. r1 - 1`` into ``out`` ``(h, W)``, the
    neighbours at the step of ``taps`` (:func:`_taps`).

    ``planes`` : encoded ``(3, H, W)``, zero where not ``valid``;
    ``valid`` : ``(H, W)`` bool or None (everything valid); ``count`` :
    ``(H, W)`` float32 participating texels (valid, plus silhouette
    background) or None. Each neighbour contributes ``(X - value)``: invalid
    ones are copies of X (contribute 0), silhouette background contributes
    ``(X - 0)``. With sums over the 3x3 window (X included: it cancels),
    ``9 M = max_c (box(count) X_c - box(valid values)_c)``; bilinear taps
    weigh each texel's part (the tap weights of one side sum to 1, so a
    window of all-valid texels still counts 9).
    """
    n = np.float32(9.0) if count is None else _box(count, r0, r1, taps)
    best = None
    for plane in planes:
        r = n * plane[r0:r1]
        r -= _box(plane, r0, r1, taps)
        best = r if best is None else np.maximum(best, r, out=best)
    # best = max_c (8X - A - ... - H); eqs. 1 and 2 divide it by 3 twice.
    np.multiply(best, np.float32(1.0 / 9.0), out=out)
    if valid is not None:
        out[~valid[r0:r1]] = 0.0


def edge_response(
    encoded: np.ndarray,
    alpha: np.ndarray | None = None,
    *,
    silhouette: bool = False,
    edge_step: float | str = 1.0,
    seam_rings: int = 0,
) -> np.ndarray:
    """M of equations 1-2: ``(H, W)`` float32, 0 wherever X itself is
    degenerate or outside the charts (alpha 0) and their seam rings.

    ``encoded`` : ``(H, W, 3)`` float32 encoded normals (may hold NaN);
    ``alpha`` : ``(H, W)`` or None (all covered). See the module notes for
    the step and for which neighbours the stencil sees.
    """
    pixels = check_normal_map(encoded)[:, :, :3]
    if alpha is not None:
        pixels = np.concatenate([pixels, np.asarray(alpha, np.float32)[:, :, None]], axis=2)
    step = resolve_edge_step(edge_step, pixels.shape[:2])
    ring = seam_ring(None if silhouette or alpha is None else pixels[:, :, 3] > 0, seam_rings)
    decoded = _Decoded(pixels, 1, ring)
    valid, count = decoded.stencil(silhouette)
    out = np.empty(decoded.bad.shape, np.float32)
    _response_band(decoded.planes, valid, count, _taps(step), 0, out.shape[0], out)
    return out


def degenerate_mask(encoded: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: texels with no usable normal (see the module notes)."""
    return _Decoded(check_normal_map(encoded)[:, :, :3], 1).bad


def seam_ring(covered: np.ndarray | None, seam_rings: int) -> np.ndarray | None:
    """``(H, W)`` bool: the alpha-0 texels within Chebyshev distance
    ``seam_rings`` of a covered texel (``covered`` ``(H, W)`` bool), or None
    when there are none (no rings, or nothing uncovered)."""
    if isinstance(seam_rings, bool) or not float(seam_rings).is_integer() or seam_rings < 0:
        raise InputError(f"seam rings must be a whole number, 0 or more, not {seam_rings!r}")
    if seam_rings == 0 or covered is None or covered.all() or not covered.any():
        return None
    r = int(seam_rings)
    # The (2R+1)^2 window is separable: 2R+1 shifted ORs down, then across.
    padded = np.pad(covered, r)
    rows = np.zeros((covered.shape[0], padded.shape[1]), bool)
    for d in range(2 * r + 1):
        rows |= padded[d : d + covered.shape[0]]
    ring = np.zeros_like(covered)
    for d in range(2 * r + 1):
        ring |= rows[:, d : d + covered.shape[1]]
    ring &= ~covered
    return ring if ring.any() else None


def _chart_labels(covered: np.ndarray, ring: np.ndarray | None) -> np.ndarray | None:
    """``(H, W)`` int: 8-connected components of the coverage, each ring
    texel taking the label of a chart nearest it (in the Chebyshev distance
    that measures the ring; a tie goes to either), 0 elsewhere; None if all
    is one chart."""
    if covered.all():
        return None
    from scipy import ndimage

    labels, _ = ndimage.label(covered, structure=np.ones((3, 3), bool))
    return labels if ring is None else ring_owners(labels, ring)


def _mixed_windows(labels: np.ndarray, taps) -> np.ndarray:
    """``(H, W)`` bool: texels whose stencil window (the taps' reach) holds
    texels of more than one chart (``labels`` of :func:`_chart_labels`, 0
    for none)."""
    from scipy import ndimage

    size = 2 * max(d for d, _ in taps) + 1
    highest = ndimage.maximum_filter(labels, size=size, mode="nearest")
    lowest = ndimage.minimum_filter(np.where(labels > 0, labels, np.iinfo(labels.dtype).max), size=size, mode="nearest")
    return highest > lowest


def _line_texels(weight: np.ndarray) -> np.ndarray:
    """``(H, W)`` bool: where an edge weight ``(H, W, C)``'s channel mean is
    below 0.5 (the mean summed plane by plane: a strided reduction over the
    channels is several times slower)."""
    total = weight[:, :, 0].copy()
    for c in range(1, weight.shape[2]):
        total += weight[:, :, c]
    total /= np.float32(weight.shape[2])
    return total < 0.5


def grow_edges(
    weight: np.ndarray,
    width: float,
    covered: np.ndarray | None = None,
    *,
    ring: np.ndarray | None = None,
    falloff: float = 1.0,
) -> np.ndarray:
    """Thicken the lines of an edge weight ``(H, W, C)`` by ``width`` texels
    with an anti-aliased falloff ``falloff`` texels wide (module notes,
    "Edge width"). ``covered`` ``(H, W)`` bool keeps growth inside each
    chart; ``ring`` ``(H, W)`` bool (:func:`seam_ring`) adds the seam rings,
    each to the chart nearest it. Returns a new array."""
    weight = np.asarray(weight, dtype=np.float32)
    if width <= 0:
        return weight.copy()
    from scipy import ndimage

    edge = _line_texels(weight)
    if covered is not None:
        edge &= covered if ring is None else covered | ring
    if not edge.any():
        return weight.copy()
    distance, (ei, ej) = ndimage.distance_transform_edt(~edge, return_indices=True)
    nearest = weight[ei, ej]
    ramp = distance.astype(np.float32) - np.float32(width)
    ramp /= np.float32(falloff)
    grown = nearest + (1.0 - nearest) * np.clip(ramp, 0.0, 1.0)[:, :, None]
    if covered is not None:
        labels = _chart_labels(covered, ring)
        if labels is not None:
            grown[labels != labels[ei, ej]] = 1.0
    return np.minimum(weight, grown)


def despeckle_lines(weight: np.ndarray, edge_step: float = 1.0, region: np.ndarray | None = None) -> np.ndarray:
    """Remove the isolated texels of an edge weight's lines (module notes,
    "Despeckle"): ``weight`` ``(H, W, C)`` float32, a line texel where its
    mean is below 0.5, ``region`` ``(H, W)`` bool where lines may be (None:
    everywhere). An isolated texel gets W = 1. Returns a new array."""
    out = np.array(weight, dtype=np.float32)
    out[_isolated(out, edge_step, region)] = 1.0
    return out


def merged_lines(weight: np.ndarray, edge_step: float = 1.0, region: np.ndarray | None = None) -> np.ndarray:
    """Merge lines at most two steps apart (module notes, "Merged lines"):
    ``weight`` ``(H, W, C)`` float32, ``region`` ``(H, W)`` bool where lines
    may be (None: everywhere). Returns a new array."""
    out = np.array(weight, dtype=np.float32)
    line = _line_texels(out)
    reach = max(1, int(round(float(edge_step))))
    height, width = line.shape
    padded_line = np.pad(line, reach)
    padded = np.pad(out, ((reach, reach), (reach, reach), (0, 0)), constant_values=1.0)

    def shifted(a, dy, dx):
        return a[reach + dy : reach + dy + height, reach + dx : reach + dx + width]

    fill = np.ones_like(out)
    for uy, ux in ((0, 1), (1, 0), (1, 1), (1, -1)):
        # The darkest line weight within reach on each side; a gap texel
        # takes the lighter of the two sides.
        sides = []
        for sign in (1, -1):
            darkest = np.ones_like(out)
            for k in range(1, reach + 1):
                dy, dx = sign * k * uy, sign * k * ux
                np.minimum(
                    darkest,
                    np.where(shifted(padded_line, dy, dx)[:, :, None], shifted(padded, dy, dx), 1.0),
                    out=darkest,
                )
            sides.append(darkest)
        lighter = np.maximum(*sides)
        between = (sides[0].mean(axis=2) < 0.5) & (sides[1].mean(axis=2) < 0.5) & ~line
        if region is not None:
            between &= region
        fill[between] = np.minimum(fill[between], lighter[between])
    return np.minimum(out, fill, out=out)


def _isolated(weight: np.ndarray, edge_step: float, region: np.ndarray | None) -> np.ndarray:
    """``(H, W)`` bool: the line texels :func:`despeckle_lines` removes."""
    line = _line_texels(weight)
    if region is not None:
        line &= region
    offsets = sorted({0} | {sign * d for d, _ in _taps(float(edge_step)) for sign in (-1, 1)})
    pad = offsets[-1]
    padded = np.pad(line, pad)  # beyond the image is no line
    height, width = line.shape
    company = np.zeros_like(line)
    for dy in offsets:
        for dx in offsets:
            if dy or dx:
                company |= padded[pad + dy : pad + dy + height, pad + dx : pad + dx + width]
    return line & ~company


def prepare(
    pixels: np.ndarray,
    *,
    edge_ramp: Ramp | None,
    filter: str = "nearest",
    silhouette: bool = False,
    edge_width: float = 0.0,
    edge_step: float | str = 1.0,
    edge_color=(0.0, 0.0, 0.0),
    seam_rings: int = 0,
    despeckle: bool = False,
    merge_lines: bool = False,
    jobs: int | None = None,
    curvature: np.ndarray | None = None,
    curvature_threshold: float = CURVATURE_THRESHOLD,
    line_mask: np.ndarray | None = None,
) -> Prepared:
    """Everything of eqs. 1-5 that does not depend on the light.

    ``pixels`` : ``(H, W, 3|4)`` float32 encoded normal map (as read; alpha
    optional). ``edge_ramp`` None turns edges off (W = 1). ``edge_step`` :
    the stencil's step in texels, or ``"auto"``; ``edge_width`` counts
    steps. ``seam_rings`` : the map's ``toonbake:seam_rings`` (an atlas's
    gutter rings that hold the surface; ignored with ``silhouette``).
    ``despeckle`` : drop isolated line texels; ``merge_lines`` : merge
    lines at most two steps apart. ``jobs``: threads (default:
    one per core). ``curvature`` : ``(H, W[, C])`` a curvature map as
    ``toonbake bake --maps curvature`` writes it (:func:`curvature_lines`);
    ``line_mask`` : ``(H, W[, C])`` in [0, 1], 1 = line (channel 0); both
    are extra edge sources, also with ``edge_ramp`` None.
    """
    check_filter(filter)
    pixels = check_normal_map(pixels)
    step = resolve_edge_step(edge_step, pixels.shape[:2])
    if edge_width < 0 or not np.isfinite(edge_width):
        raise OptionError("edge_width", f"must be 0 or more steps, not {edge_width:g}")
    color = np.asarray(edge_color, dtype=np.float32).reshape(3)
    ring = seam_ring(None if silhouette or pixels.shape[2] < 4 else pixels[:, :, 3] > 0, seam_rings)
    decoded = _Decoded(pixels, jobs, ring)
    height, width = decoded.alpha.shape
    covered = decoded.alpha > 0
    region = covered if ring is None else covered | ring
    factor = np.empty((height, width, 4), np.float32)
    factor[:, :, 3] = decoded.alpha
    lines = None if curvature is None else curvature_lines(curvature, region, curvature_threshold)
    mask = None if line_mask is None else line_mask_weight(line_mask, region)
    if edge_ramp is None and lines is None and mask is None:
        factor[:, :, :3] = 1.0
        return Prepared(normals=decoded.normals, factor=factor, offset=None, response=None)

    grow = edge_width > 0
    response = None
    if edge_ramp is None:  # crease or mask lines only
        weight = np.ones((height, width, 3), np.float32) if grow else factor[:, :, :3]
        weight[...] = 1.0
    else:
        valid, count = decoded.stencil(silhouette)
        taps = _taps(step)
        response = np.empty((height, width), np.float32)
        weight = np.empty((height, width, edge_ramp.channels), np.float32) if grow else factor[:, :, :3]
        n = np.float32(edge_ramp.size)

        def band(r0: int, r1: int) -> None:
            _response_band(decoded.planes, valid, count, taps, r0, r1, response[r0:r1])
            # Eq. 4 at t = 1 - M, as a texel position: t n = n - M n.
            x = response[r0:r1] * -n
            x += n
            weight[r0:r1] = sample_position(edge_ramp.values, x, filter)

        _run_bands(band, height, jobs)
        if ring is not None:
            # A ring texel whose window reaches another chart's texels (the
            # rings of two charts meet in a narrow gutter) would see two
            # different surfaces side by side: it draws no line.
            labels = _chart_labels(covered, ring)
            blind = ring & _mixed_windows(labels, taps) if labels is not None else ring & False
            if blind.any():
                response[blind] = 0.0
                weight[blind] = sample_position(edge_ramp.values, np.full(int(blind.sum()), n), filter)
        if despeckle:
            weight[_isolated(weight, step, region)] = 1.0
        if merge_lines:
            weight[...] = merged_lines(weight, step, region)
    if lines is not None:
        weight[lines] = 0.0
    if mask is not None:
        np.minimum(weight, mask[:, :, None], out=weight)
    if grow:
        weight = grow_edges(weight, edge_width * step, covered, ring=ring, falloff=step)
        factor[:, :, :3] = weight
    offset = None
    if np.any(color != 0):
        offset = np.zeros_like(factor)
        offset[:, :, :3] = color * (1.0 - factor[:, :, :3])
    return Prepared(normals=decoded.normals, factor=factor, offset=offset, response=response)


def resolve_edge_step(edge_step: float | str, shape: tuple[int, int]) -> float:
    """The edge stencil's step in texels for a map of ``shape`` (H, W):
    ``"auto"`` is :func:`toonbake.conventions.auto_edge_step`; a number is
    itself (ValueError unless positive and finite)."""
    if isinstance(edge_step, str):
        if edge_step.strip().lower() != "auto":
            raise OptionError("edge_step", f"must be auto or a number of texels, not {edge_step!r}")
        return auto_edge_step(shape[1], shape[0])
    step = float(edge_step)
    if not (np.isfinite(step) and step > 0):
        raise OptionError("edge_step", f"must be a positive number of texels, not {edge_step!r}")
    return step


def curvature_lines(curvature: np.ndarray, covered: np.ndarray, threshold: float = CURVATURE_THRESHOLD) -> np.ndarray:
    """``(H, W)`` bool: crease lines from a curvature map (``c`` in [0, 1],
    0.5 flat, channel 0 used): covered texels with ``|2 c - 1| > threshold``,
    ridges and valleys alike. They join the edge set with weight 0, so
    ``edge_width`` and ``edge_color`` apply to them too."""
    if not (0.0 <= threshold < 1.0):
        raise OptionError("curvature_threshold", f"must be in [0, 1), not {threshold:g}")
    c = _plane(curvature, covered.shape, "curvature map")
    with np.errstate(invalid="ignore"):
        return covered & (np.abs(2.0 * c - 1.0) > threshold)


def line_mask_weight(line_mask: np.ndarray, covered: np.ndarray) -> np.ndarray:
    """``(H, W)`` float32 edge weight of a line mask (channel 0 of
    ``(H, W[, C])``, 1 = line, clamped to [0, 1], NaN no line): ``1 - mask``
    on ``covered`` ``(H, W)`` bool texels, 1 elsewhere."""
    mask = _plane(line_mask, covered.shape, "line mask")
    weight = np.ones(covered.shape, np.float32)
    weight[covered] = 1.0 - np.clip(np.nan_to_num(mask[covered], nan=0.0), 0.0, 1.0)
    return weight


def light_vector(light, *, param: str = "light") -> np.ndarray:
    """A light direction as a unit float64 3-vector; OptionError if it has none."""
    v = np.asarray(light, dtype=np.float64).reshape(-1)
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise OptionError(param, "must be three finite numbers X,Y,Z")
    length = float(np.sqrt(v @ v))
    if length < 1e-12:
        raise OptionError(param, "is a zero vector; it has no direction")
    return v / length


#: The default colour of the specular and rim bands.
WHITE = (1.0, 1.0, 1.0)

#: The view vector of an atlas when none is given: the front view of a
#: y-up map (the direction of view azimuth 0, elevation 0).
DEFAULT_VIEW = (0.0, 0.0, 1.0)


def light_list(light, *, param: str = "light") -> tuple[np.ndarray, np.ndarray]:
    """One light or several: ``(directions (k, 3) float64 unit, intensities
    (k,) float64)``.

    ``light`` is one light (``X,Y,Z`` or ``X,Y,Z,I``, a flat sequence) or a
    sequence of them (each of 3 or 4 numbers); I > 0, default 1.
    OptionError naming ``param`` otherwise."""
    flat = np.asarray(light, dtype=object)
    items = [light] if flat.ndim == 1 and not any(np.ndim(x) for x in flat) else list(light)
    if not items:
        raise OptionError(param, "needs at least one light")
    directions, intensities = [], []
    for item in items:
        try:
            v = np.asarray(item, dtype=np.float64).reshape(-1)
        except (TypeError, ValueError):
            raise OptionError(param, f"{item!r} is not X,Y,Z or X,Y,Z,I") from None
        if v.shape not in ((3,), (4,)) or not np.all(np.isfinite(v)):
            raise OptionError(param, "must be three finite numbers X,Y,Z, or four X,Y,Z,I")
        intensity = float(v[3]) if v.shape == (4,) else 1.0
        if not intensity > 0:
            raise OptionError(param, f"intensity must be more than 0, not {intensity:g}")
        directions.append(light_vector(v[:3], param=param))
        intensities.append(intensity)
    return np.array(directions), np.array(intensities)


def view_vector(view, *, param: str = "view_vector") -> np.ndarray:
    """A view vector (towards the viewer) as a unit float64 3-vector."""
    return light_vector(view, param=param)


def check_controls(*, specular=None, rim=None, shadow_color=None, specular_color=WHITE, rim_color=WHITE) -> None:
    """OptionError unless the band thresholds and colours are in range
    (module notes, "Toon controls")."""
    if specular is not None and not (0.0 < float(specular) < 1.0):
        raise OptionError("specular", f"must be in (0, 1), not {float(specular):g}")
    if rim is not None and not (0.0 < float(rim) <= 1.0):
        raise OptionError("rim", f"must be in (0, 1], not {float(rim):g}")
    for option, colour in (
        ("shadow_color", shadow_color),
        ("specular_color", specular_color),
        ("rim_color", rim_color),
    ):
        if colour is None:
            continue
        c = np.asarray(colour, dtype=np.float64).reshape(-1)
        if c.shape != (3,) or not np.all((c >= 0) & (c <= 1)):
            raise OptionError(option, "must be three values in [0, 1]")


def toon_colour(
    normals: np.ndarray,
    directions: np.ndarray,
    intensities: np.ndarray,
    *,
    ramp: Ramp,
    filter: str = "nearest",
    ndl: str | None = None,
    view=DEFAULT_VIEW,
    albedo: np.ndarray | None = None,
    occlusion: np.ndarray | None = None,
    shadow_color=None,
    specular: float | None = None,
    specular_color=WHITE,
    rim: float | None = None,
    rim_color=WHITE,
) -> np.ndarray:
    """Steps 1-6 of the module notes' "Toon controls" (everything but the
    edges): ``(..., 3)`` float32 display RGB.

    normals : ``(3, ...)`` float32 planes of unit normals (zero where
    degenerate); directions ``(k, 3)`` unit and intensities ``(k,)``
    (:func:`light_list`); view : ``(3,)`` one view vector, or ``(3, ...)``
    planes of unit view vectors (one per fragment); albedo ``(..., 3)``;
    occlusion ``(...)``."""
    check_filter(filter)
    ndl = ramp.ndl if ndl is None else ndl
    if ndl not in NDL_MAPPINGS:
        raise OptionError("ndl", f"{ndl!r} is not one of {', '.join(NDL_MAPPINGS)}")
    check_controls(
        specular=specular, rim=rim, shadow_color=shadow_color, specular_color=specular_color, rim_color=rim_color
    )
    normals = np.asarray(normals, dtype=np.float32)
    directions = np.asarray(directions, dtype=np.float64).reshape(-1, 3)
    intensities = np.asarray(intensities, dtype=np.float64).reshape(-1)

    def dot(vector) -> np.ndarray:
        vx, vy, vz = (np.float32(c) for c in vector) if np.ndim(vector) == 1 else vector
        out = normals[0] * vx
        out += normals[1] * vy
        out += normals[2] * vz
        return out

    t = np.zeros(normals.shape[1:], np.float32)
    lit = np.zeros(normals.shape[1:], bool) if shadow_color is not None else None
    for direction, intensity in zip(directions, intensities):
        d = dot(direction)
        if lit is not None:
            lit |= d > 0
        ti = np.clip(d, 0.0, 1.0, out=d) if ndl == "clamp" else (d + np.float32(1.0)) * np.float32(0.5)
        t += ti * np.float32(intensity)
    np.clip(t, 0.0, 1.0, out=t)
    if occlusion is not None:
        a = np.clip(np.nan_to_num(np.asarray(occlusion, np.float32), nan=1.0), 0.0, 1.0)
        t *= a
    t *= np.float32(ramp.size)  # the texel position x = t n
    colour = sample_position(ramp.values, t, filter)
    if albedo is not None:
        colour *= np.asarray(albedo, np.float32)
    if lit is not None:
        shadow = ~lit
        colour[shadow] *= np.asarray(shadow_color, np.float32)
    if specular is not None or rim is not None:
        view = np.asarray(view, dtype=np.float64 if np.ndim(view) == 1 else np.float32)
        if view.ndim == 1:
            view = view_vector(view)
    if specular is not None:
        best = np.full(normals.shape[1:], -np.inf, np.float32)
        for direction in directions:
            half = (
                direction + view
                if view.ndim == 1
                else direction.astype(np.float32).reshape((3,) + (1,) * (view.ndim - 1)) + view
            )
            length = np.sqrt(np.sum(half * half, axis=0))
            if view.ndim == 1:
                if length < 1e-12:
                    continue  # L = -V: no half vector, no highlight
                np.maximum(best, dot(half / length), out=best)
            else:
                with np.errstate(divide="ignore", invalid="ignore"):
                    nh = dot(half / length)
                nh[~(length > 1e-6)] = -np.inf
                np.maximum(best, nh, out=best)
        colour[best > np.float32(specular)] = np.asarray(specular_color, np.float32)
    if rim is not None:
        nv = dot(view)
        colour[(nv < np.float32(rim)) & (nv > np.float32(-1.0))] = np.asarray(rim_color, np.float32)
    return colour


def _has_controls(intensities, controls: dict) -> bool:
    return (
        len(intensities) != 1
        or intensities[0] != 1.0
        or any(controls[name] is not None for name in ("albedo", "occlusion", "shadow_color", "specular", "rim"))
    )


def shade_prepared(
    prepared: Prepared,
    light,
    *,
    ramp: Ramp | str,
    filter: str = "nearest",
    ndl: str | None = None,
    jobs: int | None = None,
    view=DEFAULT_VIEW,
    albedo: np.ndarray | None = None,
    occlusion: np.ndarray | None = None,
    shadow_color=None,
    specular: float | None = None,
    specular_color=WHITE,
    rim: float | None = None,
    rim_color=WHITE,
) -> np.ndarray:
    """Equations 3 and 5 for one light: ``(H, W, 4)`` float32 display RGB and
    straight alpha. ``ndl`` None uses the ramp's own mapping; ``jobs``:
    threads (default: one per core).

    ``light``: one light or several (:func:`light_list`); the toon controls
    (module notes): ``view`` ``(3,)`` the atlas's view vector, ``albedo``
    ``(H, W, 3)`` / ``occlusion`` ``(H, W[, C])`` images (another size of
    the same aspect ratio is resampled, :func:`texel_map`),
    ``shadow_color``, ``specular`` T, ``specular_color``, ``rim`` W,
    ``rim_color``. ``ramp``: a :class:`~toonbake.ramps.Ramp`, a built-in
    name or texels (:func:`toonbake.ramps.as_ramp`)."""
    check_filter(filter)
    ramp = as_ramp(ramp)
    ndl = ramp.ndl if ndl is None else ndl
    if ndl not in NDL_MAPPINGS:
        raise OptionError("ndl", f"{ndl!r} is not one of {', '.join(NDL_MAPPINGS)}")
    if ramp.channels != 3:
        raise ValueError("a shade ramp has three channels")
    directions, intensities = light_list(light)
    controls = dict(albedo=albedo, occlusion=occlusion, shadow_color=shadow_color, specular=specular, rim=rim)
    normals, factor, offset = prepared.normals, prepared.factor, prepared.offset
    out = np.empty(factor.shape, np.float32)
    if _has_controls(intensities, controls):
        check_controls(
            specular=specular, rim=rim, shadow_color=shadow_color, specular_color=specular_color, rim_color=rim_color
        )
        view = view_vector(view)
        shape = prepared.shape
        albedo = None if albedo is None else texel_map(albedo, shape, what="albedo map")
        occlusion = (
            None if occlusion is None else texel_map(occlusion, shape, what="occlusion map", channels=1)[:, :, 0]
        )

        def toon_band(r0: int, r1: int) -> None:
            colour = toon_colour(
                normals[:, r0:r1],
                directions,
                intensities,
                ramp=ramp,
                filter=filter,
                ndl=ndl,
                view=view,
                albedo=None if albedo is None else albedo[r0:r1],
                occlusion=None if occlusion is None else occlusion[r0:r1],
                shadow_color=shadow_color,
                specular=specular,
                specular_color=specular_color,
                rim=rim,
                rim_color=rim_color,
            )
            np.multiply(colour, factor[r0:r1, :, :3], out=out[r0:r1, :, :3])
            out[r0:r1, :, 3] = factor[r0:r1, :, 3]
            if offset is not None:
                out[r0:r1] += offset[r0:r1]

        _run_bands(toon_band, out.shape[0], jobs)
        return out
    # Rows of (R, G, B, 1): one gather and one multiply by factor give (C W, alpha).
    table = np.ones((ramp.size, 4), np.float32)
    table[:, :3] = ramp.values
    deltas = table_deltas(table) if filter == "linear" else None
    # The ramp coordinate as a texel position x = t n, folded into the dot
    # product: clamp: t = N.L (clamped by the lookup); half: t = (1 + N.L)/2.
    n = ramp.size
    scale, shift = (n, 0.0) if ndl == "clamp" else (n / 2, n / 2)
    lx, ly, lz = (directions[0] * scale).astype(np.float32)
    shift = np.float32(shift)

    def band(r0: int, r1: int) -> None:
        x = normals[0, r0:r1] * lx
        x += normals[1, r0:r1] * ly
        x += normals[2, r0:r1] * lz
        if shift:
            x += shift
        np.multiply(sample_position(table, x, filter, deltas), factor[r0:r1], out=out[r0:r1])
        if offset is not None:
            out[r0:r1] += offset[r0:r1]

    _run_bands(band, out.shape[0], jobs)
    return out


@dataclass(frozen=True)
class Style:
    """The shading options of ``toonbake shade`` (:func:`prepare` and
    :func:`shade_prepared` take them), as one value: the preview, the viewer
    and the live shader shade with the same ones."""

    ramp: Ramp
    edge_ramp: Ramp | None
    filter: str = "nearest"
    ndl: str | None = None
    edge_width: float = 0.0
    edge_color: tuple = (0.0, 0.0, 0.0)
    edge_step: float | str = "auto"
    seam_rings: int = 0  # the normal map's seam-aware gutter (its header's toonbake:seam_rings)
    despeckle: bool = False
    merge_lines: bool = False
    jobs: int | None = None
    # The toon controls (module notes, "Toon controls"); the view vector is
    # the camera's, per fragment. albedo (h, w, 3) display values and
    # occlusion (h, w) float32 are textures sampled at the UVs.
    shadow_color: tuple | None = None
    specular: float | None = None
    specular_color: tuple = (1.0, 1.0, 1.0)
    rim: float | None = None
    rim_color: tuple = (1.0, 1.0, 1.0)
    albedo: np.ndarray | None = field(default=None, compare=False, repr=False)
    occlusion: np.ndarray | None = field(default=None, compare=False, repr=False)

    @property
    def bands(self) -> dict:
        """The light-independent toon controls as shade_prepared's keywords."""
        return dict(
            shadow_color=self.shadow_color,
            specular=self.specular,
            specular_color=self.specular_color,
            rim=self.rim,
            rim_color=self.rim_color,
        )

    def prepare(self, pixels: np.ndarray, *, silhouette: bool) -> Prepared:
        return prepare(
            pixels,
            edge_ramp=self.edge_ramp,
            filter=self.filter,
            silhouette=silhouette,
            edge_width=self.edge_width,
            edge_step=self.edge_step,
            edge_color=self.edge_color,
            seam_rings=self.seam_rings,
            despeckle=self.despeckle,
            merge_lines=self.merge_lines,
            jobs=self.jobs,
        )

    def shade(self, prepared: Prepared, light, *, view=None) -> np.ndarray:
        """The atlas shaded as ``shade`` does; ``view`` its one view vector
        (default (0, 0, 1)); the albedo and occlusion textures are the
        atlas's own (resampled to its size)."""
        extra = dict(self.bands, albedo=self.albedo, occlusion=self.occlusion)
        if view is not None:
            extra["view"] = tuple(view)
        return shade_prepared(
            prepared, light, ramp=self.ramp, filter=self.filter, ndl=self.ndl, jobs=self.jobs, **extra
        )
