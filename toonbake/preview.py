"""Previews: the low mesh rendered with its toon atlas or its normal map, from
an orbit camera, beside the high mesh, with a similarity figure.

Primary rays only, through :class:`toonbake.rays.RayScene` (the one Embree
module): each pixel sample's nearest hit gives a triangle and barycentrics,
those give the hit's UV, and the UV a bilinear texture lookup. No second
renderer, no lighting beyond the paper's shading.

Camera
    :class:`toonbake.camera.Camera` (views, framing and rays are written
    there, once, for billboards and previews): ``--view AZ,EL`` puts the
    camera in direction ``L(AZ, EL)`` of the sweep formula from the centre of
    the bounding sphere, image right and up as for a billboard.
    ``orthographic`` frames the sphere (radius times ``1 + 2 margin``)
    exactly as a billboard does, across the *shorter* side of a ``W x H``
    image; pixels are square. ``perspective`` puts the eye at distance
    ``D = R / sin(fov / 2)`` (R the framed radius) so that the sphere's
    silhouette touches the shorter sides too; ``fov`` is the full angle
    across the shorter side. Pixel (column i, row j) is sampled at
    ``(i + 0.5, j + 0.5)`` (:mod:`toonbake.conventions`), or at the
    :func:`toonbake.raster.sample_offsets` of the pixel with ``samples > 1``.
    A render is :func:`toonbake.camera.trace`, then shading.

Texture lookup
    ``UV = (1 - u - v) uv0 + u uv1 + v uv2`` of the hit triangle, then
    bilinear filtering with texel centres at ``u = (i + 0.5) / w``,
    ``v = 1 - (j + 0.5) / h`` and clamp to edge (as a GPU's
    ``CLAMP_TO_EDGE`` sampler, which is what the glTF export asks for).
    The four texels are weighted by their alpha as well (an atlas's alpha is
    chart coverage): a lookup on a chart border reads the chart, never an
    unpadded gutter. Where all four have alpha 0 the plain bilinear value is
    used. The render's own alpha is geometric coverage (the fraction of a
    pixel's samples that hit the mesh), never the texture's alpha.

Fragment shading (``--shading fragment``, the default)
    Eqs. 1-5 per screen sample, as the paper's fragment program: the
    sample's UV, 9 taps of the normal map at ``UV + (dx, dy) S / (w, h)``
    (dx, dy in -1, 0, 1; S the edge step resolved on the map's size), each
    a :func:`sample_bilinear` lookup *with* its alpha weighting, so a tap on
    a chart border reads the chart (and its seam ring where the bake marks
    it covered), never unpadded gutter; a tap with no covered texel or no
    usable normal counts as a copy of X (a billboard's background as
    encoded 0), as ``shade``'s stencil does. Then M, W = EdgeRamp(1 - M), N
    from the centre tap, C = ShadeRamp(N.L) and C' = C W + E (1 - W). The
    taps at integer offsets commute with bilinear filtering, so M is the
    atlas's M interpolated: at texel centres this is ``shade`` exactly, and
    band edges stay smooth at any magnification. ``--edge-width K`` takes
    the atlas's grown weight (:func:`grown_weight`) looked up bilinearly,
    ``W = min`` of the two. Without a map the interpolated mesh normal is
    shaded per sample and :mod:`toonbake.outline` draws the lines.

Atlas shading (``--shading atlas``: "exactly as ``toonbake shade`` would")
    The paper's edges are a Laplacian over the *normal map's texels*
    (eqs. 1-2), so a pixel cannot be shaded from its looked-up normal alone.
    Live shading therefore shades the whole atlas in memory with
    :func:`toonbake.toon.prepare` and :func:`toonbake.toon.shade_prepared`
    (the same ramps, light, filter, edge ramp, width and colour as
    ``shade``) and textures the mesh with that atlas: a live preview equals
    a preview textured with ``shade``'s output, up to that file's
    quantisation.

Mesh normals in atlas mode (the high mesh, and the low mesh without a map)
    The mesh's normals are interpolated at each hit as the bake does
    (:func:`toonbake.geometry.interpolate`), averaged over a pixel's samples and
    renormalised, into an object-space normal image with alpha = coverage.
    That image is shaded by the same two functions, so the ramp and light
    are the same; its edges are eqs. 1-2 on the rendered normal image
    (screen space: one pixel, not one texel, per stencil step), with the
    atlas stencil (``silhouette=False``: pixels off the mesh are not
    seen), so the high render gets no silhouette outline, as the atlas has
    none.

Lines
    Outlines and crease lines (:mod:`toonbake.outline`) are drawn over every
    panel, per pixel sample, then averaged with it (:func:`_resolve`).

Similarity
    :func:`compare` gives the angle between two renders' normals per pixel
    over the pixels both cover fully (alpha 1): for the low render the
    normal map's normals (decoded from the bilinear lookup of the encoded
    map, renormalised), or its interpolated mesh normals without a map; for
    the high render its interpolated normals. The figure reported is the
    mean, in degrees, with the median, 95th percentile and maximum.

Everything is vectorised numpy over float32 images ``(H, W, C)``, row 0 at
the top; geometry float64.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

import numpy as np

from toonbake import outline, ramps
from toonbake.camera import (  # noqa: F401 (the camera and trace, re-exported under preview's names)
    BLOCK_RAYS as _BLOCK_RAYS,
    DEFAULT_FOV,
    PROJECTIONS,
    Camera,
    MeshScene,
    Surface,
    View,
    as_view,
    block_bytes,
    check_budget as _check_budget,
    check_projection,
    framing_sphere,
    make_camera,
    unit as _unit,
)
from toonbake.conventions import NO_NORMAL, decode_normals, encode_normals
from toonbake.errors import ImageError, MeshError, OptionError
from toonbake.meshio import Mesh
from toonbake.outline import Lines
from toonbake.toon import (
    DEFAULT_VIEW as ATLAS_VIEW,
    MIN_NORMAL_LENGTH,
    Style,
    light_list,
    light_vector,
    resolve_edge_step,
    seam_ring,
    toon_colour,
)

SHADINGS = ("fragment", "atlas")
#: A three-quarter view from above: shows the form better than the front.
DEFAULT_VIEW = "30,20"
LIGHT_SPACES = ("object", "view")
_BYTES_PER_SAMPLE = 16 + 48  # the kept hit (prim, u, v) + per-block temporaries
_BYTES_PER_PIXEL = 4 * 4 * 8  # a handful of float32 RGBA / normal images per panel


def parse_size(text: str, *, param: str = "size") -> tuple[int, int]:
    """``WxH`` (or ``N`` for a square) to ``(width, height)``; OptionError
    naming ``param`` otherwise."""
    word = str(text).strip().lower()
    parts = word.split("x")
    try:
        if len(parts) not in (1, 2) or not all(p.strip().isdigit() for p in parts):
            raise ValueError
        width, height = (int(parts[0]), int(parts[-1]))
    except ValueError:
        raise OptionError(param, f"{text!r} is not a size WxH in pixels (e.g. 640x480, or 512 for a square)") from None
    if width < 1 or height < 1 or width > 32768 or height > 32768:
        raise OptionError(param, f"{text!r}: width and height must be 1 to 32768 pixels")
    return width, height


def turntable_views(view, frames: int, *, up: str = "y") -> list[View]:
    """``frames`` views around the up axis: frame k at azimuth
    ``AZ + 360 k / frames``, the elevation of ``view`` (frame 0 is ``view``)."""
    if not isinstance(frames, (int, np.integer)) or frames < 1:
        raise OptionError("turntable", f"must be 1 or more frames, not {frames}")
    first = as_view(view, up)
    return [first] + [View(first.azimuth + 360.0 * k / frames, first.elevation) for k in range(1, frames)]


def estimate_bytes(width: int, height: int, samples: int, *, panels: int = 1) -> int:
    """Upper estimate of a render's peak memory (one view), before any of it
    is allocated."""
    pixels = width * height
    block = block_bytes(pixels, width, samples, 120)
    return int(pixels * samples * _BYTES_PER_SAMPLE * panels + pixels * _BYTES_PER_PIXEL * (panels + 2) + block)


def check_budget(width: int, height: int, samples: int, *, panels: int, max_memory: int) -> int:
    need = estimate_bytes(width, height, samples, panels=panels)
    return _check_budget(need, max_memory, what="preview", width=width, height=height, samples=samples)


def sample_bilinear(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """Bilinear lookup of ``texture`` ``(h, w, C)`` at ``uv`` ``(..., 2)``
    (module notes: texel centres, clamp to edge, alpha-weighted when C is
    4): ``(..., C)`` float32."""
    texture = np.asarray(texture, dtype=np.float32)
    h, w, channels = texture.shape
    uv = np.asarray(uv, dtype=np.float64)
    shape = uv.shape[:-1]
    uv = uv.reshape(-1, 2)
    x = np.clip(uv[:, 0] * w - 0.5, 0.0, w - 1)
    y = np.clip((1.0 - uv[:, 1]) * h - 0.5, 0.0, h - 1)
    x0 = np.minimum(x.astype(np.intp), w - 1)
    y0 = np.minimum(y.astype(np.intp), h - 1)
    fx = (x - x0).astype(np.float32)[:, None]
    fy = (y - y0).astype(np.float32)[:, None]
    x1 = np.minimum(x0 + 1, w - 1)
    y1 = np.minimum(y0 + 1, h - 1)
    flat = texture.reshape(-1, channels)
    corners = [flat[y0 * w + x0], flat[y0 * w + x1], flat[y1 * w + x0], flat[y1 * w + x1]]
    weights = [(1 - fx) * (1 - fy), fx * (1 - fy), (1 - fx) * fy, fx * fy]
    plain = sum(c * wt for c, wt in zip(corners, weights))
    if channels == 4:
        alpha = [np.clip(np.nan_to_num(c[:, 3:4]), 0.0, 1.0) for c in corners]
        aw = [wt * a for wt, a in zip(weights, alpha)]
        total = sum(aw)
        weighted = sum(c[:, :3] * wt for c, wt in zip(corners, aw))
        covered = total[:, 0] > 0
        plain[covered, :3] = weighted[covered] / total[covered]
    return plain.reshape(shape + (channels,)).astype(np.float32)


@dataclass(frozen=True, eq=False)
class Render:
    """One rendered panel.

    rgba : (H, W, 4) float32 display RGB, straight alpha = coverage (no background)
    normals : (H, W, 3) float32 unit object-space normals the panel stands
        for (the normal map's, or the mesh's), zero off the mesh
    coverage : (H, W) float32
    """

    rgba: np.ndarray
    normals: np.ndarray
    coverage: np.ndarray
    surface: Surface


def _average_samples(values: np.ndarray, hit: np.ndarray) -> np.ndarray:
    """Mean over a pixel's hit samples: ``values`` (H, W, K, C) -> (H, W, C)."""
    count = hit.sum(axis=2)[..., None]
    total = np.where(hit[..., None], values, 0.0).sum(axis=2)
    return np.divide(total, count, out=np.zeros(total.shape, np.float64), where=count > 0).astype(np.float32)


def render_texture(
    scene: MeshScene,
    camera: Camera,
    texture: np.ndarray,
    *,
    normal_map: np.ndarray | None = None,
    samples: int = 1,
    surface: Surface | None = None,
    lines: Lines | None = None,
) -> Render:
    """The mesh (with UVs) textured with ``texture`` ``(h, w, 3|4)``
    display values: a toon atlas, or a normal map shaded by
    :func:`shade_atlas` (``--shading atlas``). ``normal_map`` (encoded, as
    read) supplies :attr:`Render.normals`; without it they are the mesh's.
    ``lines`` are drawn over it (:func:`line_coverage`)."""
    surface = surface or scene.trace(camera, samples=samples)
    uv = scene.uvs(surface)
    hit = surface.hit
    texture = np.asarray(texture, dtype=np.float32)
    colour = np.zeros(hit.shape + (3,), np.float32)
    colour[hit] = sample_bilinear(texture, uv[hit])[:, :3]
    if normal_map is None:
        normals, _ = scene.normals(surface)
    else:
        normals = mapped_normals(surface, uv, normal_map)
    return Render(_resolve(scene, camera, surface, colour, lines), normals, surface.coverage, surface)


def _resolve(scene: MeshScene, camera: Camera, surface: Surface, colour: np.ndarray, lines: Lines | None) -> np.ndarray:
    """Per-sample colours ``(H, W, K, 3)`` (display values) with ``lines``
    drawn over them, averaged over each pixel's samples: ``(H, W, 4)``
    straight alpha. Without lines alpha is the coverage; with them a
    sample's line coverage c gives it ``(1 - c) shading + c line`` and alpha
    ``(1 - c) hit + c``, so lines just outside the silhouette show."""
    hit = surface.hit
    rgba = np.empty(hit.shape[:2] + (4,), np.float32)
    if lines is None or not lines.any:
        rgba[..., :3] = _average_samples(colour, hit)
        rgba[..., 3] = surface.coverage
        return rgba
    ink = line_coverage(scene, camera, surface, lines)[..., None]
    alpha = np.where(hit[..., None], 1.0 - ink, 0.0)
    premultiplied = (colour * alpha + ink * np.asarray(lines.color, np.float32)).mean(axis=2)
    alpha = (alpha + ink).mean(axis=2)
    rgba[..., :3] = np.divide(premultiplied, alpha, out=np.zeros_like(premultiplied), where=alpha > 0)
    rgba[..., 3] = alpha[..., 0]
    return rgba


# The screen-space lines live in toonbake.outline (over the camera and its
# trace); kept here under the names preview callers know.
line_coverage = outline.line_coverage
_visible_creases = outline.visible_creases


def mapped_normals(surface: Surface, uv: np.ndarray, normal_map: np.ndarray) -> np.ndarray:
    """The normal map's normals at the hits (bilinear lookup of the encoded
    map, decoded), averaged over each pixel's samples: (H, W, 3) float32."""
    hit = surface.hit
    pixels = np.asarray(normal_map, dtype=np.float32)
    n = np.zeros(hit.shape + (3,), np.float32)
    n[hit] = decode_normals(sample_bilinear(pixels[:, :, : 4 if pixels.shape[2] >= 4 else 3], uv[hit])[:, :3])
    return _unit(n.sum(axis=2))


def shade_atlas(normal_map: np.ndarray, style: Style, light, *, silhouette: bool = False, view=None) -> np.ndarray:
    """``toonbake shade`` of a normal map, in memory: ``(h, w, 4)`` display
    RGB, straight alpha."""
    return style.shade(style.prepare(normal_map, silhouette=silhouette), light, view=view)


def normal_image(normals: np.ndarray, coverage: np.ndarray) -> np.ndarray:
    """A rendered normal image as a normal map: ``(H, W, 4)`` float32,
    RGB = (N + 1) / 2, A = coverage, background 0.5 grey with alpha 0."""
    image = np.empty(normals.shape[:2] + (4,), np.float32)
    image[..., :3] = encode_normals(normals)
    image[..., 3] = coverage
    image[coverage <= 0] = NO_NORMAL
    return image


def render_normals(
    scene: MeshScene,
    camera: Camera,
    style: Style,
    light,
    *,
    samples: int = 1,
    surface: Surface | None = None,
    lines: Lines | None = None,
) -> Render:
    """The mesh shaded from its own interpolated normals, ``--shading
    atlas`` (module notes); ``lines`` drawn over it."""
    surface = surface or scene.trace(camera, samples=samples)
    normals, coverage = scene.normals(surface)
    # A rendered normal image: its one view vector is the camera's axis
    # (exact for orthographic; the centre ray's for perspective). No UVs here:
    # albedo and occlusion textures do not apply to mesh normals.
    plain = replace(style, albedo=None, occlusion=None)
    rgba = shade_atlas(
        normal_image(normals, coverage), plain, light, silhouette=False, view=tuple(camera.frame.direction)
    )
    if lines is not None and lines.any:
        rgba = _resolve(scene, camera, surface, np.broadcast_to(rgba[:, :, None, :3], surface.prim.shape + (3,)), lines)
    return Render(rgba, normals, coverage, surface)


def shade_normals(
    normals: np.ndarray,
    style: Style,
    light,
    *,
    view: np.ndarray | None = None,
    albedo: np.ndarray | None = None,
    occlusion: np.ndarray | None = None,
) -> np.ndarray:
    """Eq. 3 per sample: unit normals ``(N, 3)`` to ramp colours ``(N, 3)``
    float32 (a zero normal takes the colour at N.L = 0).

    With several lights or the toon controls of ``style``
    (:func:`toonbake.toon.toon_colour`): ``view`` ``(N, 3)`` unit vectors
    towards the camera (or ``(3,)``; default (0, 0, 1)), ``albedo``
    ``(N, 3)`` and ``occlusion`` ``(N,)`` sampled at the fragments."""
    directions, intensities = light_list(light)
    bands = style.bands
    if (
        len(intensities) != 1
        or intensities[0] != 1.0
        or albedo is not None
        or occlusion is not None
        or any(bands[k] is not None for k in ("shadow_color", "specular", "rim"))
    ):
        normals = np.asarray(normals, dtype=np.float32)
        view = ATLAS_VIEW if view is None else np.asarray(view, np.float32)
        return toon_colour(
            normals.T,
            directions,
            intensities,
            ramp=style.ramp,
            filter=style.filter,
            ndl=style.ndl,
            view=view if np.ndim(view) == 1 else np.ascontiguousarray(view.T),
            albedo=albedo,
            occlusion=occlusion,
            **bands,
        )
    light = directions[0]
    ndl = np.asarray(normals, dtype=np.float32) @ light_vector(light).astype(np.float32)
    mapping = style.ndl or style.ramp.ndl
    check_ndl(mapping)
    t = np.clip(ndl, 0.0, 1.0) if mapping == "clamp" else (1.0 + ndl) * 0.5
    return ramps.sample(style.ramp, t, filter=style.filter)


def check_ndl(ndl: str) -> None:
    if ndl not in ramps.NDL_MAPPINGS:
        raise OptionError("ndl", f"{ndl!r} is not one of {', '.join(ramps.NDL_MAPPINGS)}")


def check_shading(shading: str) -> None:
    if shading not in SHADINGS:
        raise OptionError("shading", f"{shading!r} is not one of {', '.join(SHADINGS)}")


def fragment_shade(
    normal_map: np.ndarray,
    uv: np.ndarray,
    style: Style,
    light,
    *,
    silhouette: bool = False,
    grown: np.ndarray | None = None,
    view: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Eqs. 1-5 at each fragment (module notes, "Fragment shading"), with
    the toon controls of ``style``: ``view`` ``(N, 3)`` unit vectors towards
    the camera (or ``(3,)``), albedo and occlusion sampled bilinearly at ``uv``.

    normal_map : (h, w, 3|4) encoded, as read; uv : (N, 2) float64 the
    fragments' texture coordinates; grown : (h, w, 4) the grown edge weight
    of ``--edge-width`` (:attr:`toonbake.toon.Prepared.factor`) or None.
    Returns ``(colour (N, 3) float32 display values, normals (N, 3) float32
    unit, zero where the map has none)``.
    """
    pixels = np.asarray(normal_map, dtype=np.float32)
    if pixels.shape[2] == 3:
        pixels = np.concatenate([pixels, np.ones(pixels.shape[:2] + (1,), np.float32)], axis=2)
    pixels = pixels[:, :, :4]
    h, w = pixels.shape[:2]
    step = resolve_edge_step(style.edge_step, (h, w))
    ring = None if silhouette else seam_ring(pixels[:, :, 3] > 0, style.seam_rings)
    if ring is not None:
        # The seam rings hold the surface continued across the chart borders:
        # taps read them as chart texels (the lookup's alpha weighting would
        # otherwise skip them), and still never the padding beyond.
        pixels = pixels.copy()
        pixels[:, :, 3][ring] = 1.0
    colour = np.empty((len(uv), 3), np.float32)
    normals = np.empty((len(uv), 3), np.float32)
    edge_color = np.asarray(style.edge_color, np.float32)

    def usable(tap):
        with np.errstate(invalid="ignore"):
            n = 2.0 * tap[:, :3] - 1.0
            length = np.sqrt(np.einsum("ij,ij->i", n, n))
            return n, length, (tap[:, 3] > 0) & (length >= MIN_NORMAL_LENGTH)

    for b0 in range(0, len(uv), _BLOCK_RAYS):
        block = uv[b0 : b0 + _BLOCK_RAYS]
        centre = sample_bilinear(pixels, block)
        n, length, valid = usable(centre)
        unit = np.where(valid[:, None], n / np.where(valid, length, 1.0)[:, None], 0.0).astype(np.float32)
        normals[b0 : b0 + len(block)] = unit
        shaded = shade_normals(
            unit,
            style,
            light,
            view=None if view is None else (view if np.ndim(view) == 1 else view[b0 : b0 + len(block)]),
            albedo=None if style.albedo is None else sample_bilinear(style.albedo[:, :, :3], block),
            occlusion=None
            if style.occlusion is None
            else sample_bilinear(np.asarray(style.occlusion, np.float32)[:, :, None], block)[:, 0],
        )
        if style.edge_ramp is not None:
            x = np.where(valid[:, None], centre[:, :3], 0.0)
            total = np.zeros_like(x)
            for dy in (-1, 0, 1):
                for dx in (-1, 0, 1):
                    if dx or dy:
                        tap = sample_bilinear(pixels, block + (dx * step / w, dy * step / h))
                        _, _, ok = usable(tap)
                        # An unusable tap is a copy of X (an atlas's gutter), or
                        # encoded 0 (a billboard's cleared background), as in shade.
                        missing = np.where(tap[:, 3:] <= 0, 0.0, x) if silhouette else x
                        total += np.where(ok[:, None], tap[:, :3], missing)
            m = np.where(valid, (8.0 * x - total).max(axis=1) / 9.0, 0.0)
            weight = ramps.sample(style.edge_ramp, np.clip(1.0 - m, 0.0, 1.0), filter=style.filter)
            weight = np.broadcast_to(weight, shaded.shape)
            if grown is not None:
                weight = np.minimum(weight, sample_bilinear(grown, block)[:, :3])
            shaded = shaded * weight + edge_color * (1.0 - weight)
        colour[b0 : b0 + len(block)] = shaded
    return colour, normals


def grown_weight(normal_map: np.ndarray, style: Style, *, silhouette: bool = False) -> np.ndarray | None:
    """The atlas's edge weight grown by ``style.edge_width`` texels
    (:func:`toonbake.toon.prepare`): ``(h, w, 4)`` float32 (W_R, W_G, W_B,
    alpha), or None when there is no width to grow."""
    if style.edge_ramp is None or style.edge_width <= 0:
        return None
    return style.prepare(normal_map, silhouette=silhouette).factor


def _needs_view(style: Style) -> bool:
    return style.specular is not None or style.rim is not None


def view_vectors(camera: Camera, points: np.ndarray) -> np.ndarray:
    """The unit vectors from object-space ``points`` ``(N, 3)`` towards the
    camera (:meth:`toonbake.camera.Camera.view_vectors`)."""
    return camera.view_vectors(points)


def render_fragment(
    scene: MeshScene,
    camera: Camera,
    style: Style,
    light,
    *,
    normal_map: np.ndarray | None = None,
    silhouette: bool = False,
    samples: int = 1,
    surface: Surface | None = None,
    lines: Lines | None = None,
    grown: np.ndarray | None = None,
) -> Render:
    """A preview panel, ``--shading fragment``: trace, then shade each
    pixel sample.

    With a normal map, eqs. 1-5 of ``normal_map`` per pixel sample
    (:func:`fragment_shade`); without one, the interpolated mesh normals
    per sample (no map edges: ``lines`` give the lines).

    Parameters
    ----------
    scene : MeshScene
        The mesh (with UVs when ``normal_map`` is given), uploaded once.
    camera : Camera
        The view (:func:`toonbake.camera.make_camera`).
    style : Style
        Ramps, filter, edges and toon controls, as ``toonbake shade``'s.
    light : light direction(s)
        ``(x, y, z)`` or a list of ``(x, y, z[, intensity])``, object space.
    normal_map : (h, w, 3|4) float32, optional
        The bake's normal map, encoded as read.
    silhouette : bool
        The map is a billboard (its background is outlined).
    samples : int
        Rays per pixel (ignored when ``surface`` is given).
    surface : Surface, optional
        This camera's trace, when already made (:func:`toonbake.camera.trace`).
    lines : Lines, optional
        Outlines and crease lines drawn over the shading.
    grown : (h, w, 4) float32, optional
        :func:`grown_weight` of the map, computed here when None (pass it in
        to reuse it across frames).

    Returns
    -------
    Render
        ``rgba`` (H, W, 4) float32 display RGB with straight alpha =
        coverage, the normals it stands for, the coverage and the surface.

    Examples
    --------
    A unit sphere lit from the camera, without lines: the centre takes the
    ramp's lit colour, the corners are transparent.

    >>> from toonbake import ramps
    >>> from toonbake.camera import bounding_sphere, make_camera
    >>> from toonbake.procedural import icosphere
    >>> ball = icosphere(3)
    >>> scene = MeshScene(ball)
    >>> camera = make_camera("front", bounding_sphere(ball.vertices), width=8, height=6)
    >>> style = Style(ramps.builtin("two-tone"), None)
    >>> panel = render_fragment(scene, camera, style, (0.0, 0.0, 1.0))
    >>> panel.rgba.shape, float(panel.rgba[3, 4, 3]), float(panel.rgba[0, 0, 3])
    ((6, 8, 4), 1.0, 0.0)
    >>> bool(np.allclose(panel.rgba[3, 4, :3], ramps.sample(style.ramp, np.ones(1))[0], atol=1e-6))
    True
    """
    surface = surface or scene.trace(camera, samples=samples)
    hit = surface.hit
    colour = np.zeros(hit.shape + (3,), np.float32)
    view = view_vectors(camera, scene.points(surface)[hit]) if _needs_view(style) else None
    if normal_map is None:
        n = surface.interpolate(scene.corner_normals)[hit]
        colour[hit] = shade_normals(_unit(n), replace(style, albedo=None, occlusion=None), light, view=view)
        normals, _ = scene.normals(surface)
    else:
        grown = grown if grown is not None else grown_weight(normal_map, style, silhouette=silhouette)
        per_sample = np.zeros(hit.shape + (3,), np.float32)
        colour[hit], per_sample[hit] = fragment_shade(
            normal_map, scene.uvs(surface)[hit], style, light, silhouette=silhouette, grown=grown, view=view
        )
        normals = _unit(per_sample.sum(axis=2))
    return Render(_resolve(scene, camera, surface, colour, lines), normals, surface.coverage, surface)


@dataclass(frozen=True, eq=False)
class Comparison:
    """Angles between two renders' normals.

    angles : (H, W) float32 degrees, NaN where not both fully covered
    """

    angles: np.ndarray

    @property
    def pixels(self) -> int:
        return int(np.isfinite(self.angles).sum())

    def summary(self) -> dict:
        a = self.angles[np.isfinite(self.angles)].astype(np.float64)
        if len(a) == 0:
            return {"pixels": 0, "mean_deg": None, "median_deg": None, "p95_deg": None, "max_deg": None}
        return {
            "pixels": int(len(a)),
            "mean_deg": float(a.mean()),
            "median_deg": float(np.median(a)),
            "p95_deg": float(np.percentile(a, 95)),
            "max_deg": float(a.max()),
        }


def compare(a: Render, b: Render) -> Comparison:
    """Per-pixel angle between ``a.normals`` and ``b.normals`` over the
    pixels both cover fully."""
    both = (a.coverage >= 1) & (b.coverage >= 1)
    dot = np.clip(np.einsum("ijk,ijk->ij", a.normals.astype(np.float64), b.normals.astype(np.float64)), -1.0, 1.0)
    angles = np.where(both, np.degrees(np.arccos(dot)), np.nan).astype(np.float32)
    return Comparison(angles)


def merge_summaries(comparisons: list[Comparison]) -> dict:
    """One summary over the pixels of several views."""
    return Comparison(np.concatenate([c.angles.reshape(-1) for c in comparisons])[None, :]).summary()


def difference_image(angles: np.ndarray, max_deg: float = 10.0) -> np.ndarray:
    """Angles (H, W) as a heat map: white at 0 to red at ``max_deg`` and
    beyond, alpha 0 where undefined (NaN). (H, W, 4) float32 display values."""
    if not (math.isfinite(max_deg) and max_deg > 0):
        raise OptionError("difference_max", f"must be a positive number of degrees, not {max_deg:g}")
    defined = np.isfinite(angles)
    t = np.clip(np.where(defined, angles, 0.0) / max_deg, 0.0, 1.0).astype(np.float32)
    out = np.empty(angles.shape + (4,), np.float32)
    out[..., 0] = 1.0
    out[..., 1] = 1.0 - t
    out[..., 2] = 1.0 - t
    out[..., 3] = defined
    out[~defined, :3] = 0.0
    return out


def side_by_side(images: list[np.ndarray]) -> np.ndarray:
    """Panels ``(H, W_i, 4)`` left to right."""
    return np.concatenate([np.asarray(i, dtype=np.float32) for i in images], axis=1)


def composite(rgba: np.ndarray, background=None) -> np.ndarray:
    """``rgba`` over an opaque ``background`` RGB (display values, as the
    frame is), or unchanged (transparent background) if None."""
    if background is None:
        return rgba
    bg = np.asarray(background, dtype=np.float32).reshape(3)
    out = np.empty_like(rgba)
    a = rgba[..., 3:4]
    out[..., :3] = rgba[..., :3] * a + bg * (1.0 - a)
    out[..., 3] = 1.0
    return out


def load_texture(path: str | os.PathLike) -> np.ndarray:
    """A colour texture as ``(h, w, 4)`` float32 display values and straight
    alpha: grey is expanded to RGB, a missing alpha is 1, an EXR (linear,
    as ``shade`` writes it) is converted to display values."""
    from toonbake.imageio import linear_to_srgb, read_image

    path = os.fspath(path)
    pixels = read_image(path).pixels
    channels = pixels.shape[2]
    if channels > 4:
        raise ImageError(f"{path}: a texture has 1 to 4 channels, not {channels}")
    out = np.ones(pixels.shape[:2] + (4,), np.float32)
    if channels in (1, 2):
        out[..., :3] = pixels[..., :1]
    else:
        out[..., :3] = pixels[..., :3]
    if channels in (2, 4):
        out[..., 3] = pixels[..., -1]
    if not np.all(np.isfinite(out)):
        raise ImageError(f"{path}: the texture holds NaN or infinite values")
    if os.path.splitext(path)[1].lower() == ".exr":
        out[..., :3] = linear_to_srgb(out[..., :3])
    return out


def require_uvs(mesh: Mesh, source: str) -> None:
    """MeshError naming ``source`` unless ``mesh`` has texture coordinates."""
    if mesh.uvs is None:
        raise MeshError(f"{source}: has no texture coordinates (vt); use the low mesh the bake wrote (NAME.low.obj)")


# toonbake.preview(...) calls toonbake.api.preview (see toonbake/__init__.py, "Public API").
__import__("toonbake")._callable_stage(__name__)
