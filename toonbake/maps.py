"""The maps a bake can write, and how each is stored.

Every map comes from the same texel samples and hits (:mod:`toonbake.bake`);
this module names them, parses ``--maps`` lists and turns a baked map
(float32 ``(H, W, C)``, as the EXR holds it) into its PNG pixels and image
attributes. Pure functions, no image I/O.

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
misses     Y: fraction of each texel's samples that missed             RGB colour-coded
distance   Y: signed hit distance / search distance                    RGB colour-coded
=========  ==========================================================  ==========================

Gutters of the first seven are padded from the nearest chart texel (as the
normal map's are) and texels whose samples all missed take the nearest
hit's value; the two diagnostics show the raw truth (0 outside charts).
"""

from __future__ import annotations

import numpy as np

from toonbake.errors import OptionError

#: Every map, in the order outputs are listed.
MAP_NAMES = ("normals", "tangent", "ao", "curvature", "height", "position", "albedo", "lines", "misses", "distance")
#: Maps written as EXR only.
EXR_ONLY = frozenset({"position"})
#: Diagnostics: not padded, colour-coded in PNG.
DIAGNOSTICS = frozenset({"misses", "distance"})

DESCRIPTIONS = {
    "normals": "object-space normal, RGB=(N+1)/2, A=coverage",
    "tangent": "tangent-space normal (MikkTSpace), RGB=(n+1)/2, A=coverage",
    "ao": "ambient occlusion, 1=open, 0=enclosed (cosine-weighted)",
    "curvature": "signed mean curvature, 0.5+0.5*clamp(H*R,-1,1), convex > 0.5",
    "height": "signed distance from the low surface to the high one along the ray (+ outside)",
    "position": "object-space hit position, RGB=XYZ, A=coverage",
    "albedo": "the high mesh's colour at the hit (texture or vertex colours), straight alpha; EXR linear, PNG sRGB",
    "lines": "the low mesh's hard edges as anti-aliased lines, 1=line (shade --line-mask)",
    "misses": "fraction of the texel's samples that found no surface",
    "distance": "signed hit distance / search distance (+ outside)",
}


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


#: PNG pixel type and colour space of maps not stored as 16-bit linear:
#: the albedo is a colour texture, 8-bit sRGB as engines and ``shade
#: --albedo`` take base colours.
PNG_TYPES = {"albedo": ("uint8", "srgb")}


def png_type(name: str) -> tuple[str, str]:
    """``(dtype, colorspace)`` of ``NAME.<name>.png`` (see :data:`PNG_TYPES`)."""
    return PNG_TYPES.get(name, ("uint16", "linear"))


def file_suffixes(maps) -> list[str]:
    """Output suffixes (``"ao.exr"``, ``"ao.png"``, ...) of ``maps``, in order."""
    out = []
    for name in maps:
        out.append(f"{name}.exr")
        if name not in EXR_ONLY:
            out.append(f"{name}.png")
    return out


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


def png_pixels(name: str, pixels: np.ndarray, info: dict, coverage: np.ndarray, missed: np.ndarray | None = None) -> np.ndarray:
    """What ``NAME.<name>.png`` stores for a baked map (values in [0, 1]).

    ``pixels`` : the EXR's float32 (H, W, C); ``info`` : the map's report
    entry (:func:`toonbake.bake.bake`); ``coverage`` (H, W) bool;
    ``missed`` (H, W) bool texels whose samples all missed (diagnostics).
    """
    if name in EXR_ONLY:
        raise ValueError(f"the {name} map is EXR only")
    if name == "height":
        scale = info["scale"]
        return np.clip(0.5 + pixels / np.float32(2.0 * scale), 0.0, 1.0).astype(np.float32)
    if name == "albedo":
        from toonbake.imageio import linear_to_srgb

        rgba = np.clip(pixels, 0.0, 1.0).astype(np.float32)
        rgba[..., :3] = linear_to_srgb(rgba[..., :3])
        return rgba
    if name == "misses":
        rgb = _lerp_ramp(pixels[..., 0], MISS_COLOURS)
        rgb[~coverage] = 0.0
        return rgb
    if name == "distance":
        rgb = _lerp_ramp(0.5 + 0.5 * pixels[..., 0], DISTANCE_COLOURS)
        if missed is not None:
            rgb[missed] = MISSED_COLOUR
        rgb[~coverage] = 0.0
        return rgb
    return np.clip(pixels, 0.0, 1.0)


def attributes(name: str, info: dict) -> dict:
    """Image header attributes (strings) for a map, beside toonbake's kind."""
    attrs = {"toonbake:map": name, "toonbake:encoding": DESCRIPTIONS[name]}
    for key, value in sorted(info.items()):
        if isinstance(value, (int, float, str)) and not isinstance(value, bool):
            attrs[f"toonbake:{name}_{key}"] = repr(value) if isinstance(value, float) else str(value)
    return attrs
