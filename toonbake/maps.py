"""The maps a bake can write: one small object per map, and their registry.

Every map comes from the same texel samples and hits (:mod:`toonbake.bake`).
A map is a thin variant of :class:`Map` (as scikit-image's ``sobel`` and
``prewitt`` are of one generic edge filter): it says what it needs, what it
adds per sample, how its texel values become its image, and how that image
is stored. :data:`MAPS` is the registry that ``--maps``, the memory estimate,
the option checks, the bake's sampler and the CLI's help read from, so a new
map is one class here (and its tests).

=========  ==========================================================  ==========================
map        EXR (linear float)                                          PNG (16-bit, linear)
=========  ==========================================================  ==========================
normals    RGBA: RGB = (N + 1) / 2 object space, A = coverage           the same
tangent    RGBA: RGB = (n + 1) / 2 in the MikkTSpace basis, A = cov.   the same
ao         Y: ambient occlusion, 1 open, 0 enclosed                    the same
curvature  Y: 0.5 + 0.5 clamp(H R, -1, 1), H signed mean curvature    the same
height     Y: signed distance low surface -> hit (mesh units)          Y: 0.5 + h / (2 scale)
position   RGBA: object-space hit position, A = coverage               (none: EXR only)
albedo     RGBA: the high mesh's linear colour, A its alpha (straight) 8-bit sRGB, straight alpha
thickness  Y: distance through the high mesh along -N (mesh units)     Y: t / scale (the largest)
lines      Y: the low mesh's hard edges, 1 = line                      the same
misses     Y: fraction of each texel's samples that missed             RGB colour-coded
distance   Y: signed hit distance / search distance                    RGB colour-coded
=========  ==========================================================  ==========================

Gutters of the maps sampled per hit are padded from the nearest chart
texel (as the normal map's are) and texels whose samples all missed take
the nearest hit's value; the two diagnostics show the raw truth (0 outside
charts).

The life of a map in a bake (every hook but :meth:`Map.image` optional):

1. :meth:`Map.check` (settings; run for every map, asked for or not, so a
   bad option is an error whatever the list), :meth:`Map.check_high`.
2. :meth:`Map.prepare_high` (the high mesh, while the low mesh is made in a
   forked process) and :meth:`Map.prepare_low` (the low mesh, in that
   process); what they return is :attr:`BakeInputs.extras` ``[name]``.
3. ``Map(inputs)`` per bake; :meth:`Map.sample` gives ``channels`` values per
   hit (:class:`Hits`), summed per texel; :meth:`Map.mean` turns the sums
   into texel values, padded with the normal map's fill.
4. :meth:`Map.image` (:class:`Texels`) -> the EXR's float32 ``(H, W, C)`` and
   its info (the report's ``map_info``, the image headers);
   :meth:`Map.report` adds sections to the report.
5. :meth:`Map.png` and :meth:`Map.attributes`: what the files store.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from toonbake.errors import OptionError

#: AO rays start this far (fraction of the diagonal) above the hit, along
#: the geometric normal, so the surface does not occlude itself in float32.
AO_OFFSET = 1e-5


@dataclass(frozen=True)
class BakeInputs:
    """What a map's per-bake object is made from (:meth:`Map.__init__`).

    settings : the :class:`toonbake.bake.BakeSettings`
    high, low : the high mesh and the low mesh as baked (UVs, ray normals)
    extras : map name -> what its :meth:`Map.prepare_high` / :meth:`Map.prepare_low` returned
    scene : the :class:`toonbake.rays.RayScene` of ``high`` (for maps that cast rays)
    diagonal : the high mesh's bounding-box diagonal (mesh units)
    groups : the bake groups' scenes (:class:`toonbake.groups.GroupScenes`) or
        None; maps that cast rays of their own cast them in the hit's group
    """

    settings: object
    high: object
    low: object
    extras: dict
    scene: object
    diagonal: float
    groups: object = None


@dataclass(frozen=True)
class Hits:
    """A chunk of N samples that hit the high mesh, as :meth:`Map.sample` reads them.

    normals : (N, 3) float32 the high mesh's unit normals at the hits
    prim : (N,) int64 triangles hit; u, v : (N,) float32 Embree's barycentrics
    ids : (N,) int64 the samples' indices (a per-sample seed)
    height : (N,) float64 signed distance low surface -> hit, when a map needs ``"height"``
    triangle, bary : (N,) low triangle and (N, 3) barycentrics of a tangent
        basis (:func:`toonbake.bake.basis_samples`), when a map needs ``"basis"``
    points, geometric : (N, 3) float32 hit points and the unit geometric
        normals of the triangles hit, when a map needs ``"points"``
    interpolate : (F, 3) per-corner values of the high mesh -> (N,) at the hits
    """

    normals: np.ndarray
    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    ids: np.ndarray
    interpolate: Callable[[np.ndarray], np.ndarray]
    height: np.ndarray | None = None
    triangle: np.ndarray | None = None
    bary: np.ndarray | None = None
    points: np.ndarray | None = None
    geometric: np.ndarray | None = None


@dataclass(frozen=True)
class Texels:
    """The bake's texels, as :meth:`Map.image` reads them (T = H W = size^2).

    where : (n,) flat indices of the texels inside charts and their padding
    covered : (H, W) bool chart texels
    miss_fraction : (H, W) float32 fraction of each texel's samples that missed
    counts : (T,) unsigned int hits per texel (the smallest type holding them)
    sums : map name -> (channels, T) float64 raw (unpadded) per-texel sums of
        the sampled maps' values
    normals : (H, W, 4) float32 the normal map
    max_distance : the search distance (mesh units)
    low : the low mesh as baked; tile : the UDIM tile baked, or None
    """

    size: int
    where: np.ndarray
    covered: np.ndarray
    miss_fraction: np.ndarray
    counts: np.ndarray
    sums: dict
    normals: np.ndarray
    max_distance: float
    low: object
    tile: int | None = None

    def filled(self, values: np.ndarray, background, channels: int | None = None) -> np.ndarray:
        """(T, C) float32: ``values`` (n, C) at :attr:`where`, ``background`` elsewhere."""
        width = values.shape[1] if channels is None else channels
        out = np.empty((self.size * self.size, width), np.float32)
        out[:] = background
        out[self.where, : values.shape[1]] = values
        return out


class Map:
    """One map a bake can write. Subclasses set the class attributes and
    override the hooks they need; the defaults are those of a map made
    after the samples (no per-sample values), stored as a 16-bit PNG."""

    #: the ``--maps`` name and the files' ``NAME.<name>.exr/png``
    name: ClassVar[str]
    #: what the values mean (the images' ``toonbake:encoding``, the CLI's help)
    description: ClassVar[str]
    #: values per sample summed per texel (0: an image made after the samples)
    channels: ClassVar[int] = 0
    #: per-sample inputs beyond the hit: ``"height"``, ``"basis"``, ``"points"`` (see :class:`Hits`)
    needs: ClassVar[frozenset] = frozenset()
    #: other maps whose per-sample sums this one reads (sampled when it is asked for)
    uses: ClassVar[tuple] = ()
    #: PNG ``(dtype, colorspace)``; ``exr_only``: no PNG is written
    png_format: ClassVar[tuple] = ("uint16", "linear")
    exr_only: ClassVar[bool] = False
    #: a diagnostic: not padded, colour-coded in PNG
    diagnostic: ClassVar[bool] = False
    #: the rays of its own it casts, for the progress line (e.g. "ambient occlusion rays")
    rays: ClassVar[str | None] = None

    def __init__(self, inputs: BakeInputs):
        self.inputs = inputs
        self.settings = inputs.settings

    @classmethod
    def check(cls, settings) -> None:
        """OptionError for a bad option of this map."""

    @classmethod
    def check_high(cls, high) -> None:
        """An error when the high mesh cannot give this map (before the bake)."""

    @classmethod
    def high_bytes(cls, faces: int, vertices: int) -> int:
        """Memory of this map's own data of the high mesh, for the budget."""
        return 0

    @classmethod
    def prepare_high(cls, high, settings, watch, say):
        """This map's data of the high mesh alone, or None; ``watch`` a
        :class:`toonbake.bake.Stopwatch`, ``say`` the progress callback."""
        return None

    @classmethod
    def prepare_low(cls, mesh, watch):
        """``(mesh, data)``: the low mesh (possibly with copies of vertices,
        faces in their order) and this map's data of it, or None."""
        return mesh, None

    def sample(self, hits: Hits) -> np.ndarray:
        """(N, channels) or (N,) values at the hits."""
        raise NotImplementedError(f"the {self.name} map has no per-sample values")

    def mean(self, part: np.ndarray, hit: np.ndarray, scale: np.ndarray) -> None:
        """Texel sums ``part`` (n, channels) float32 -> texel values, in place;
        ``hit`` (n,) whether the texel had hits, ``scale`` (n,) 1 / hits (0 without)."""
        part *= scale[:, None]

    def image(self, texels: Texels, values: np.ndarray | None) -> tuple[np.ndarray, dict]:
        """The EXR's float32 ``(H, W, C)`` and the map's info (JSON values,
        deterministic); ``values`` (n, channels) at ``texels.where``."""
        raise NotImplementedError

    def report(self) -> dict:
        """Sections this map adds to the bake's report (after the bake)."""
        return {}

    @classmethod
    def png(cls, pixels: np.ndarray, info: dict, coverage: np.ndarray, missed: np.ndarray | None) -> np.ndarray:
        """What ``NAME.<name>.png`` stores (values in [0, 1]); see :func:`png_pixels`."""
        return np.clip(pixels, 0.0, 1.0)


def _shape(flat: np.ndarray, size: int) -> np.ndarray:
    return flat.reshape(size, size, flat.shape[1])


class Normals(Map):
    name = "normals"
    description = "object-space normal, RGB=(N+1)/2, A=coverage"

    def image(self, texels, values):
        return texels.normals, {}


class Tangent(Map):
    name = "tangent"
    description = "tangent-space normal (MikkTSpace), RGB=(n+1)/2, A=coverage"
    channels = 3
    needs = frozenset({"basis"})

    @classmethod
    def check(cls, settings):
        if settings.green not in ("up", "down"):
            raise OptionError("green", f"must be up (OpenGL) or down (DirectX), not {settings.green!r}")

    @classmethod
    def prepare_low(cls, mesh, watch):
        from toonbake.tangent import corner_tangents, split_tangent_seams

        with watch("tangents"):
            corners = corner_tangents(mesh.vertices, mesh.faces, mesh.normals, mesh.uvs)
            # Where a vertex's corners got different tangents (a UV fold), copies
            # of it let the tangents be stored per vertex; faces keep their order,
            # so the raster stays valid.
            split, tangents = split_tangent_seams(mesh, corners)
        return split, {"corners": corners.astype(np.float32), "tangents": tangents}

    def __init__(self, inputs):
        from toonbake.tangent import TangentFrame

        super().__init__(inputs)
        low = inputs.low
        self.frame = TangentFrame(
            corners=inputs.extras[self.name]["corners"], normals=low.normals.astype(np.float32), faces=low.faces
        )

    def sample(self, hits):
        from toonbake.tangent import tangent_space_normals

        return tangent_space_normals(self.frame, hits.triangle, hits.bary, hits.normals, green=self.settings.green)

    def mean(self, part, hit, scale):
        # A normal: renormalised (the mean of unit vectors is shorter).
        length = np.sqrt(np.einsum("ij,ij->i", part, part))
        part *= np.where(hit, 1.0 / np.maximum(length, 1e-30), 0.0).astype(np.float32)[:, None]

    def image(self, texels, values):
        t = np.empty((texels.size**2, 4), np.float32)
        t[:, :3] = (0.5, 0.5, 1.0)  # flat beyond the padding, as tangent-space maps are cleared
        t[texels.where, :3] = values * np.float32(0.5) + np.float32(0.5)
        t[:, 3] = texels.covered.reshape(-1)
        return _shape(t, texels.size), {"basis": "MikkTSpace", "green": self.settings.green}


class AmbientOcclusion(Map):
    name = "ao"
    description = "ambient occlusion, 1=open, 0=enclosed (cosine-weighted)"
    channels = 1
    needs = frozenset({"points"})
    rays = "ambient occlusion rays"

    @classmethod
    def check(cls, settings):
        if not isinstance(settings.ao_rays, (int, np.integer)) or settings.ao_rays < 1:
            raise OptionError("ao_rays", f"must be a whole number of rays, 1 or more, not {settings.ao_rays!r}")
        _check_length("ao_distance", settings.ao_distance)

    def __init__(self, inputs):
        super().__init__(inputs)
        s = self.settings
        self.distance = s.ao_distance if s.ao_distance is not None else s.ao_distance_fraction * inputs.diagonal
        self.rays_cast = 0

    def sample(self, hits):
        from toonbake import ao

        s = self.settings
        self.rays_cast += len(hits.ids) * s.ao_rays
        options = dict(rays=s.ao_rays, distance=self.distance, offset=AO_OFFSET * self.inputs.diagonal)
        if self.inputs.groups is not None:  # bake groups: only the group's own high objects occlude
            return self.inputs.groups.occlusion(
                hits.prim, hits.points, hits.normals, hits.geometric, hits.ids, **options
            )
        return ao.occlusion(self.inputs.scene, hits.points, hits.normals, hits.geometric, hits.ids, **options)

    def image(self, texels, values):
        return _shape(texels.filled(values, 1.0), texels.size), {
            "rays": int(self.settings.ao_rays),
            "distance": float(self.distance),
        }

    def report(self):
        return {
            "ao": {
                "rays_per_sample": int(self.settings.ao_rays),
                "distance": float(self.distance),
                "rays_cast": int(self.rays_cast),
            }
        }


class Curvature(Map):
    name = "curvature"
    description = "signed mean curvature, 0.5+0.5*clamp(H*R,-1,1), convex > 0.5"
    channels = 1

    @classmethod
    def check(cls, settings):
        _check_length("curvature_radius", settings.curvature_radius)
        _check_length("curvature_radius", settings.curvature_radius_fraction)

    @classmethod
    def high_bytes(cls, faces, vertices):
        return faces * (12 + 72 + 8 * 3 * 7) + vertices * 120  # corner values, curvature temporaries

    @classmethod
    def prepare_high(cls, high, settings, watch, say):
        from toonbake.curvature import mean_curvature

        say("computing the high mesh's curvature")
        with watch("curvature"):
            return mean_curvature(high.vertices, high.faces).astype(np.float32)[high.faces]

    def sample(self, hits):
        return hits.interpolate(self.inputs.extras[self.name])

    def image(self, texels, values):
        from toonbake import curvature

        h = texels.filled(values, 0.0)[:, 0]
        s, diagonal = self.settings, self.inputs.diagonal
        radius = s.curvature_radius
        if radius is None and s.curvature_radius_fraction is not None:
            radius = s.curvature_radius_fraction * diagonal
        automatic = radius is None
        if automatic:
            radius = curvature.auto_radius(h[texels.covered.reshape(-1)], fallback=diagonal)
        info = {
            "radius": float(radius),
            "radius_source": "auto (99th percentile of |H|)" if automatic else "option",
            "method": "cotangent Laplace-Beltrami, mixed Voronoi areas",
        }
        return curvature.encode(h, radius).reshape(texels.size, texels.size, 1), info


class Height(Map):
    name = "height"
    description = "signed distance from the low surface to the high one along the ray (+ outside)"
    channels = 1
    needs = frozenset({"height"})

    def sample(self, hits):
        return hits.height

    def image(self, texels, values):
        h = texels.filled(values, 0.0)
        inside = h[texels.covered.reshape(-1), 0]
        lo = float(inside.min()) if len(inside) else 0.0
        hi = float(inside.max()) if len(inside) else 0.0
        scale = max(abs(lo), abs(hi)) or float(texels.max_distance)
        return _shape(h, texels.size), {"min": lo, "max": hi, "scale": scale, "units": "mesh"}

    @classmethod
    def png(cls, pixels, info, coverage, missed):
        return np.clip(0.5 + pixels / np.float32(2.0 * info["scale"]), 0.0, 1.0).astype(np.float32)


class Position(Map):
    name = "position"
    description = "object-space hit position, RGB=XYZ, A=coverage"
    channels = 3
    needs = frozenset({"points"})
    exr_only = True

    def sample(self, hits):
        return hits.points

    def image(self, texels, values):
        p = texels.filled(values, 0.0, channels=4)
        p[:, 3] = texels.covered.reshape(-1)
        return _shape(p, texels.size), {}


class Albedo(Map):
    name = "albedo"
    description = "the high mesh's colour at the hit (texture or vertex colours), straight alpha; EXR linear, PNG sRGB"
    channels = 4
    # A colour texture: 8-bit sRGB, as engines and ``shade --albedo`` take base colours.
    png_format = ("uint8", "srgb")

    @classmethod
    def check_high(cls, high):
        from toonbake.albedo import require_colour

        require_colour(high, "the high mesh")

    @classmethod
    def high_bytes(cls, faces, vertices):
        return faces * 3 * 16  # corner UVs (float64) or colours (float32 RGBA)

    def __init__(self, inputs):
        from toonbake.albedo import ColourLookup

        super().__init__(inputs)
        self.lookup = ColourLookup(inputs.high)

    def sample(self, hits):
        return self.lookup.at(hits.prim, hits.u, hits.v)

    def image(self, texels, values):
        # Padded like the other maps; beyond the padding, transparent black.
        return _shape(texels.filled(values, 0.0), texels.size), {"source": self.lookup.source}

    @classmethod
    def png(cls, pixels, info, coverage, missed):
        from toonbake.imageio import linear_to_srgb

        rgba = np.clip(pixels, 0.0, 1.0).astype(np.float32)
        rgba[..., :3] = linear_to_srgb(rgba[..., :3])
        return rgba


class Thickness(Map):
    """How thick the high mesh is behind each hit: the distance along the
    inverted hit normal to the next surface of the high mesh (one ray per
    sample, at most the diagonal long), 0 where nothing is behind (an open
    sheet). For translucency and subsurface scattering: thin parts let
    light through. The ray starts :data:`AO_OFFSET` of the diagonal below
    the hit, clear of its own triangle; that offset is added back."""

    name = "thickness"
    description = "distance through the high mesh behind the hit along -N (mesh units; 0: nothing behind)"
    channels = 1
    needs = frozenset({"points"})
    rays = "thickness rays"

    def sample(self, hits):
        n = np.asarray(hits.normals, np.float32)
        g = (
            hits.geometric
            * np.where(np.einsum("ij,ij->i", hits.geometric, n) < 0, np.float32(-1.0), np.float32(1.0))[:, None]
        )
        offset = np.float32(AO_OFFSET * self.inputs.diagonal)
        origins = hits.points - offset * g
        if self.inputs.groups is not None:  # bake groups: only the group's own high objects are behind
            behind = self.inputs.groups.intersect(hits.prim, origins, -n, self.inputs.diagonal)
        else:
            behind = self.inputs.scene.intersect(origins, -n, self.inputs.diagonal)
        return np.where(behind.prim >= 0, behind.t + float(offset), 0.0)

    def image(self, texels, values):
        t = texels.filled(values, 0.0)
        inside = t[texels.covered.reshape(-1), 0]
        hi = float(inside.max()) if len(inside) else 0.0
        return _shape(t, texels.size), {"max": hi, "scale": hi or float(self.inputs.diagonal), "units": "mesh"}

    @classmethod
    def png(cls, pixels, info, coverage, missed):
        return np.clip(pixels / np.float32(info["scale"]), 0.0, 1.0).astype(np.float32)


class Lines(Map):
    """The low mesh's hard edges (over the crease angle) drawn along their
    UV images, on both sides of each seam, one ``auto`` edge step wide
    (:func:`toonbake.conventions.auto_edge_step`), so they match the normal
    map's own lines at every map size. For assets whose creases are in the
    low geometry itself (``toonbake shade --line-mask``)."""

    name = "lines"
    description = "the low mesh's hard edges as anti-aliased lines, 1=line (shade --line-mask)"

    def image(self, texels, values):
        from toonbake import geometry
        from toonbake.conventions import auto_edge_step
        from toonbake.raster import line_mask

        low, size, crease_angle = texels.low, texels.size, self.settings.crease_angle
        uvs = low.uvs
        if texels.tile is not None:  # drawn on the tile's UVs (shifted; other tiles' lines fall off the map)
            from toonbake.udim import tile_offset

            uvs = uvs - tile_offset(texels.tile)
        crease = geometry.crease_edges(low.vertices, low.faces, crease_angle)
        face, edge = np.nonzero(crease)
        corners = uvs[low.faces]
        segments = np.stack([corners[face, edge], corners[face, (edge + 1) % 3]], axis=1)
        width = auto_edge_step(size, size)
        mask = (
            line_mask(segments, size, size, line_width=width) if len(segments) else np.zeros((size, size), np.float32)
        )
        return mask[..., None], {
            "crease_angle": float(crease_angle),
            "width": float(width),
            "edges": int(len(segments) // 2),
        }


def _lerp_ramp(t: np.ndarray, stops: np.ndarray) -> np.ndarray:
    """Piecewise-linear colour ramp: ``t`` (...) in [0, 1], ``stops`` (n, 3)."""
    x = np.clip(np.asarray(t, dtype=np.float32), 0.0, 1.0) * (len(stops) - 1)
    i = np.minimum(np.floor(x).astype(np.int64), len(stops) - 2)
    f = (x - i)[..., None]
    return (stops[i] * (1 - f) + stops[i + 1] * f).astype(np.float32)


#: misses: all hit (dark green) -> half missed (amber) -> all missed (red).
MISS_COLOURS = np.array([[0.10, 0.45, 0.15], [1.0, 0.75, 0.1], [1.0, 0.05, 0.05]], np.float32)
#: distance: search limit inside (blue) -> on the low surface (white) ->
#: search limit outside (red); texels that missed are magenta.
DISTANCE_COLOURS = np.array([[0.05, 0.2, 1.0], [1.0, 1.0, 1.0], [1.0, 0.1, 0.05]], np.float32)
MISSED_COLOUR = np.array([1.0, 0.0, 1.0], np.float32)


class Misses(Map):
    name = "misses"
    description = "fraction of the texel's samples that found no surface"
    diagnostic = True

    def image(self, texels, values):
        covered, miss = texels.covered, texels.miss_fraction
        return np.where(covered, miss, 0.0).astype(np.float32)[..., None], {
            "texels_missed": int((covered & (miss >= 1)).sum())
        }

    @classmethod
    def png(cls, pixels, info, coverage, missed):
        rgb = _lerp_ramp(pixels[..., 0], MISS_COLOURS)
        rgb[~coverage] = 0.0
        return rgb


class Distance(Map):
    name = "distance"
    description = "signed hit distance / search distance (+ outside)"
    diagnostic = True
    uses = ("height",)

    def image(self, texels, values):
        size, counts, max_distance = texels.size, texels.counts, texels.max_distance
        hit_texel = (counts > 0).reshape(size, size)
        mean = (texels.sums["height"][0] / np.maximum(counts, 1)).reshape(size, size)
        d = np.where(hit_texel, mean / max_distance, 0.0)
        info = {
            "search_distance": float(max_distance),
            "max_abs": float(np.abs(d[hit_texel]).max()) if hit_texel.any() else 0.0,
        }
        return d.astype(np.float32)[..., None], info

    @classmethod
    def png(cls, pixels, info, coverage, missed):
        rgb = _lerp_ramp(0.5 + 0.5 * pixels[..., 0], DISTANCE_COLOURS)
        if missed is not None:
            rgb[missed] = MISSED_COLOUR
        rgb[~coverage] = 0.0
        return rgb


def _check_length(param: str, value) -> None:
    if value is not None and not (np.isfinite(value) and value > 0):
        raise OptionError(param, f"must be a positive length, not {value!r}")


#: The registry: every map, in the order outputs (and ``--maps`` lists) go.
MAPS: dict[str, type[Map]] = {
    m.name: m
    for m in (
        Normals,
        Tangent,
        AmbientOcclusion,
        Curvature,
        Height,
        Position,
        Albedo,
        Thickness,
        Lines,
        Misses,
        Distance,
    )
}
#: Every map's name, in the order outputs are listed.
MAP_NAMES = tuple(MAPS)
#: Maps written as EXR only.
EXR_ONLY = frozenset(n for n, m in MAPS.items() if m.exr_only)
#: Diagnostics: not padded, colour-coded in PNG.
DIAGNOSTICS = frozenset(n for n, m in MAPS.items() if m.diagnostic)
DESCRIPTIONS = {n: m.description for n, m in MAPS.items()}
#: PNG pixel type and colour space of maps not stored as 16-bit linear.
PNG_TYPES = {n: m.png_format for n, m in MAPS.items() if m.png_format != Map.png_format}


def maps_help() -> str:
    """The CLI's ``--maps`` help, from the registry."""
    return "Maps to bake, comma-separated: " + ", ".join(MAP_NAMES) + "."


def parse_maps(text: str | list | tuple) -> tuple[str, ...]:
    """``"normals,ao"`` (or a list) -> the maps in :data:`MAP_NAMES` order.
    OptionError naming ``--maps`` on an unknown or empty list."""
    items = text.split(",") if isinstance(text, str) else list(text)
    names = [str(item).strip().lower() for item in items]
    names = [n for n in names if n]
    if not names:
        raise OptionError("maps", "names no map; choose from " + ", ".join(MAP_NAMES))
    unknown = [n for n in names if n not in MAP_NAMES]
    if unknown:
        raise OptionError("maps", f"unknown map {unknown[0]!r}; choose from " + ", ".join(MAP_NAMES))
    return tuple(n for n in MAP_NAMES if n in names)


def check_options(settings) -> None:
    """Every map's option checks (:meth:`Map.check`), in registry order."""
    for m in MAPS.values():
        m.check(settings)


def sampled(maps) -> tuple[str, ...]:
    """The maps whose per-sample values a bake of ``maps`` sums: those with
    channels, and those another map uses, in registry order."""
    wanted = set(maps).union(*(MAPS[name].uses for name in maps))
    return tuple(n for n, m in MAPS.items() if n in wanted and m.channels)


def png_type(name: str) -> tuple[str, str]:
    """``(dtype, colorspace)`` of ``NAME.<name>.png`` (see :data:`PNG_TYPES`)."""
    return MAPS[name].png_format if name in MAPS else Map.png_format


def file_suffixes(maps) -> list[str]:
    """Output suffixes (``"ao.exr"``, ``"ao.png"``, ...) of ``maps``, in order."""
    out = []
    for name in maps:
        out.append(f"{name}.exr")
        if name not in EXR_ONLY:
            out.append(f"{name}.png")
    return out


def png_pixels(
    name: str, pixels: np.ndarray, info: dict, coverage: np.ndarray, missed: np.ndarray | None = None
) -> np.ndarray:
    """What ``NAME.<name>.png`` stores for a baked map (values in [0, 1]).

    ``pixels`` : the EXR's float32 (H, W, C); ``info`` : the map's report
    entry (:func:`toonbake.bake.bake`); ``coverage`` (H, W) bool;
    ``missed`` (H, W) bool texels whose samples all missed (diagnostics).
    """
    if name in EXR_ONLY:
        raise ValueError(f"the {name} map is EXR only")
    return MAPS[name].png(pixels, info, coverage, missed)


def attributes(name: str, info: dict) -> dict:
    """Image header attributes (strings) for a map, beside toonbake's kind."""
    attrs = {"toonbake:map": name, "toonbake:encoding": DESCRIPTIONS[name]}
    for key, value in sorted(info.items()):
        if isinstance(value, (int, float, str)) and not isinstance(value, bool):
            attrs[f"toonbake:{name}_{key}"] = repr(value) if isinstance(value, float) else str(value)
    return attrs
