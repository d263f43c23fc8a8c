"""The paper's fragment program, live: the GLSL ES 3.00 sources shipped in
``toonbake/glsl`` and the textures and uniforms they need.

``toon.glsl`` computes, per texel, what :func:`toonbake.toon.prepare` and
:func:`toonbake.toon.shade_prepared` compute (eqs. 1-5, the atlas and
billboard stencil rules, the edge step, nearest or linear ramps, edge
colour, alpha) plus the toon controls (several lights with intensities,
occlusion, albedo, shadow colour, specular and rim bands). ``quad.vert`` /
``quad.frag`` wrap it as a full-screen pass, one fragment per texel: a
WebGL2 page draws it into a framebuffer of the map's size and gets the
atlas ``toonbake shade`` writes (within 1/255 at 8 bits; tests/test_glsl.py).

:func:`inputs` turns a normal map and a :class:`toonbake.preview.Style`
into :class:`Live`: float32 texture arrays (rows top-down, uploaded as is:
image row 0 is texture row 0) and the uniforms, named as in ``toon.glsl``.
Options that are not evaluated per fragment (edge width, despeckle, merged
lines) raise OptionError; curvature lines and line masks are not taken.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from importlib import resources

import numpy as np

from toonbake.errors import InputError, OptionError

#: The shader library's sources (package data, toonbake/glsl).
SOURCES = ("toon.glsl", "quad.vert", "quad.frag", "USAGE.md")

#: The lights toon.glsl takes at most (its TOON_MAX_LIGHTS).
MAX_LIGHTS = 4

#: quad.frag's marker line where toon.glsl goes.
INCLUDE = "//#include toon.glsl"

#: Texture units the wrapper binds each sampler to.
TEXTURE_UNITS = {"u_normal_map": 0, "u_stencil": 1, "u_ramp": 2, "u_albedo": 3, "u_occlusion": 4}


def source(name: str) -> str:
    """The text of one of :data:`SOURCES`."""
    if name not in SOURCES:
        raise ValueError(f"no shader source {name!r}; there are {', '.join(SOURCES)}")
    return resources.files("toonbake.glsl").joinpath(name).read_text(encoding="utf-8")


def shader_files() -> dict[str, str]:
    """What ``toonbake export --shader DIR`` writes: file name -> text (the
    GLSL sources and the three.js usage note)."""
    return {name: source(name) for name in SOURCES}


def fragment_source() -> str:
    """quad.frag with toon.glsl in place of its include line (a complete
    GLSL ES 3.00 fragment shader)."""
    frag = source("quad.frag")
    if INCLUDE not in frag:
        raise RuntimeError("quad.frag lost its include marker")
    return frag.replace(INCLUDE, source("toon.glsl"))


@dataclass(frozen=True, eq=False)
class Live:
    """What the shader needs for one normal map and style.

    textures : name -> float32 ``(H, W, 4)`` array, rows top-down (upload
        as RGBA32F, NEAREST, row 0 first); ``u_stencil`` only when the map
        needs one. uniforms : name -> (kind, value), kind one of ``1i``,
        ``1f``, ``3f``, ``3fv``, ``1fv`` (WebGL's ``uniform<kind>``; bools
        are ``1i``).
    """

    textures: dict = field(default_factory=dict)
    uniforms: dict = field(default_factory=dict)


def ramp_texture(ramp, edge_ramp=None) -> np.ndarray:
    """The packed ramp texture: ``(2, n, 4)`` float32, row 0 the shade
    ramp's RGB, row 1 the edge ramp's (one channel repeated; 1 without
    edges), alpha 1; ``n`` the larger size, each row padded with its last
    texel (the shader reads only its ramp's own texels)."""
    if ramp.channels != 3:
        raise ValueError("a shade ramp has three channels")
    n = max(ramp.size, edge_ramp.size if edge_ramp is not None else 1)
    out = np.ones((2, n, 4), np.float32)
    out[0, :, :3] = ramp.values[np.minimum(np.arange(n), ramp.size - 1)]
    if edge_ramp is not None:
        values = np.broadcast_to(edge_ramp.values, (edge_ramp.size, 3))
        out[1, :, :3] = values[np.minimum(np.arange(n), edge_ramp.size - 1)]
    return out


def stencil_texture(
    pixels: np.ndarray, *, silhouette: bool, seam_rings: int = 0, edge_step: float = 1.0
) -> np.ndarray | None:
    """The stencil's validity ``(H, W)`` float32 for an atlas with seam rings
    (None when the shader's own rule, seen where alpha > 0, is the whole
    story: billboards, atlases without rings).

    1: the taps see the texel (covered, or in the ring); 0.5: seen by its
    neighbours but it draws no line itself (a ring texel whose window
    reaches another chart, as :func:`toonbake.toon.prepare`); 0: unseen,
    a copy of X. ``pixels`` ``(H, W, C)`` float32; ``edge_step`` in texels.
    """
    from toonbake import toon

    if silhouette or pixels.shape[2] < 4:
        return None
    alpha = np.nan_to_num(np.clip(pixels[:, :, 3], 0.0, 1.0), nan=0.0)
    covered = alpha > 0
    ring = toon.seam_ring(covered, seam_rings)
    if ring is None:
        return None
    out = (covered | ring).astype(np.float32)
    labels = toon._chart_labels(covered, ring)
    if labels is not None:
        out[ring & toon._mixed_windows(labels, toon._taps(float(edge_step)))] = 0.5
    return out


def _rgba(image: np.ndarray, what: str) -> np.ndarray:
    """An ``(H, W[, C])`` image as float32 ``(H, W, 4)`` (grey repeated, alpha 1 if absent)."""
    a = np.asarray(image, dtype=np.float32)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[2] < 1:
        raise InputError(f"{what}: an image needs (H, W[, C]) pixels, not {a.shape}")
    out = np.ones(a.shape[:2] + (4,), np.float32)
    out[:, :, :3] = a[:, :, :3] if a.shape[2] >= 3 else a[:, :, :1]
    if a.shape[2] == 4:
        out[:, :, 3] = a[:, :, 3]
    return out


def _colour(value, param: str) -> tuple:
    c = np.asarray(value, dtype=np.float64).reshape(-1)
    if c.shape != (3,) or not np.all(np.isfinite(c)):
        raise OptionError(param, "must be three numbers R,G,B")
    return tuple(float(x) for x in c)


def inputs(
    pixels: np.ndarray,
    style,
    lights,
    *,
    silhouette: bool = False,
    view=None,
    albedo: np.ndarray | None = None,
    occlusion: np.ndarray | None = None,
    shadow_color=None,
    specular: float | None = None,
    specular_color=(1.0, 1.0, 1.0),
    rim: float | None = None,
    rim_color=(1.0, 1.0, 1.0),
) -> Live:
    """Textures and uniforms for ``toon.glsl`` of a normal map ``(H, W, 3|4)``
    float32 (encoded, as read) shaded with ``style``
    (:class:`toonbake.preview.Style`; its ``seam_rings`` is the map's
    header's) lit by ``lights`` (one or several, each ``(x, y, z[, I])``:
    :func:`toonbake.toon.light_list`; at most :data:`MAX_LIGHTS`), seen
    from the ``view`` vector (default :data:`toonbake.toon.DEFAULT_VIEW`). ``albedo`` ``(h, w, 3|4)`` display RGB and
    ``occlusion`` ``(h, w[, C])`` (channel 0) are sampled bilinearly at the
    texel centres. ``specular`` in (0, 1) and ``rim`` in (0, 1] turn the bands on.
    """
    from toonbake import ramps, toon

    pixels = toon.check_normal_map(pixels)
    ramps.check_filter(style.filter)
    for name, on in (
        ("edge_width", style.edge_width > 0),
        ("despeckle", style.despeckle),
        ("merge_lines", style.merge_lines),
    ):
        if on:
            raise OptionError(name, "is not evaluated per fragment; the shader draws the stencil's lines only")
    ndl = style.ramp.ndl if style.ndl is None else style.ndl
    if ndl not in ramps.NDL_MAPPINGS:
        raise OptionError("ndl", f"{ndl!r} is not one of {', '.join(ramps.NDL_MAPPINGS)}")
    step = toon.resolve_edge_step(style.edge_step, pixels.shape[:2])
    directions, intensity = toon.light_list(lights)
    if len(directions) > MAX_LIGHTS:
        raise OptionError("light", f"the shader takes at most {MAX_LIGHTS} lights, not {len(directions)}")
    v = toon.view_vector(toon.DEFAULT_VIEW if view is None else view)
    toon.check_controls(
        specular=specular, rim=rim, shadow_color=shadow_color, specular_color=specular_color, rim_color=rim_color
    )

    textures = {
        "u_normal_map": _rgba(pixels, "normal map") if pixels.shape[2] == 3 else np.ascontiguousarray(pixels[:, :, :4])
    }
    stencil = stencil_texture(pixels, silhouette=silhouette, seam_rings=style.seam_rings, edge_step=step)
    if stencil is not None:
        textures["u_stencil"] = _rgba(stencil, "stencil")
    textures["u_ramp"] = ramp_texture(style.ramp, style.edge_ramp)
    if albedo is not None:
        textures["u_albedo"] = _rgba(albedo, "albedo")
    if occlusion is not None:
        textures["u_occlusion"] = _rgba(
            np.asarray(occlusion, np.float32)[..., 0] if np.ndim(occlusion) == 3 else occlusion, "occlusion"
        )

    padded = np.zeros((MAX_LIGHTS, 3))
    padded[: len(directions)] = directions
    weights = np.zeros(MAX_LIGHTS)
    weights[: len(intensity)] = intensity
    uniforms = {
        "u_has_stencil": ("1i", int(stencil is not None)),
        "u_silhouette": ("1i", int(bool(silhouette))),
        "u_edge_step": ("1f", float(step)),
        "u_shade_size": ("1i", style.ramp.size),
        "u_edge_size": ("1i", style.edge_ramp.size if style.edge_ramp is not None else 1),
        "u_edges": ("1i", int(style.edge_ramp is not None)),
        "u_filter": ("1i", ramps.FILTERS.index(style.filter)),
        "u_ndl": ("1i", ramps.NDL_MAPPINGS.index(ndl)),
        "u_edge_color": ("3f", _colour(style.edge_color, "edge_color")),
        "u_light_count": ("1i", len(directions)),
        "u_lights": ("3fv", [float(x) for x in padded.reshape(-1)]),
        "u_light_intensity": ("1fv", [float(x) for x in weights]),
        "u_has_occlusion": ("1i", int(occlusion is not None)),
        "u_has_albedo": ("1i", int(albedo is not None)),
        "u_has_shadow_color": ("1i", int(shadow_color is not None)),
        "u_shadow_color": ("3f", _colour(shadow_color if shadow_color is not None else (1, 1, 1), "shadow_color")),
        "u_specular": ("1f", float(specular) if specular is not None else 0.0),
        "u_specular_color": ("3f", _colour(specular_color, "specular_color")),
        "u_rim": ("1f", float(rim) if rim is not None else 0.0),
        "u_rim_color": ("3f", _colour(rim_color, "rim_color")),
        "u_view": ("3f", tuple(float(x) for x in v)),
    }
    return Live(textures=textures, uniforms=uniforms)
