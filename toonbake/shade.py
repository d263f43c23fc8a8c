"""The atlas-shading stage: a normal map (and its header) to its toon image.

:func:`shade` is :func:`toonbake.toon.prepare` (decode, stencil, edge
weight: all that does not depend on the light), then
:func:`toonbake.toon.shade_prepared` (the light, the ramp and the toon
controls). The paper's equations 1-5, the stencil's rules for atlases and
billboards, the edge step, width and colour and the toon controls are
written once, in :mod:`toonbake.toon` (its module notes), since the sweep,
the preview and the live shader shade with them too. What is this stage's
own is reading the normal map's header: whether its alpha is a silhouette
(:func:`detect_silhouette`) and how many seam rings its gutters hold
(:func:`header_seam_rings`).

Everything here is pure numpy over float32 ``(H, W, C)`` arrays. Image files
(the normal map, its extra maps, the shaded output with its bit depth and
sRGB tag) are read and written in :mod:`toonbake.imageio`, at the edge.
"""

from __future__ import annotations

import numpy as np

from toonbake.conventions import SEAM_RINGS_ATTRIBUTE
from toonbake.errors import InputError
from toonbake.ramps import Ramp, as_ramp

# The toon equations' names stay importable from here (``shade.prepare``,
# ``shade.light_list``, ...: the CLI, the API and the tests use them so);
# they are written once, in toon. check_normal_map and texel_map come from
# textures the same way.
from toonbake.toon import (  # noqa: F401
    CURVATURE_THRESHOLD,
    DEFAULT_VIEW,
    MIN_NORMAL_LENGTH,
    WHITE,
    Prepared,
    check_controls,
    check_normal_map,
    curvature_lines,
    degenerate_mask,
    despeckle_lines,
    edge_response,
    grow_edges,
    light_list,
    light_vector,
    line_mask_weight,
    merged_lines,
    prepare,
    resolve_edge_step,
    seam_ring,
    shade_prepared,
    texel_map,
    toon_colour,
    view_vector,
)

#: Header attribute the bake (``atlas``) and billboard (``billboard``)
#: commands write into their normal maps.
KIND_ATTRIBUTE = "toonbake:kind"


def header_seam_rings(attributes: dict | None, *, source: str = "normal map") -> int:
    """The ``toonbake:seam_rings`` header attribute as an int (0 when
    absent); InputError naming ``source`` unless it is a whole number >= 0."""
    value = (attributes or {}).get(SEAM_RINGS_ATTRIBUTE)
    if value is None:
        return 0
    try:
        rings = float(str(value).strip())
    except ValueError:
        rings = -1.0
    if not (rings >= 0 and rings.is_integer()):
        raise InputError(f"{source}: header {SEAM_RINGS_ATTRIBUTE} = {value!r} is not a whole number of rings")
    return int(rings)


def shade(
    pixels: np.ndarray,
    light,
    *,
    ramp: Ramp | str,
    edge_ramp: Ramp | None,
    filter: str = "nearest",
    ndl: str | None = None,
    silhouette: bool = False,
    edge_width: float = 0.0,
    edge_step: float | str = 1.0,
    edge_color=(0.0, 0.0, 0.0),
    seam_rings: int = 0,
    despeckle: bool = False,
    merge_lines: bool = False,
    line_mask: np.ndarray | None = None,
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
    """Shade a normal map ``(H, W, 3|4)`` lit from ``light`` (object space;
    one light or several, :func:`light_list`): ``(H, W, 4)`` float32 display
    RGB and straight alpha. The options are :func:`prepare`'s and
    :func:`shade_prepared`'s; see :mod:`toonbake.toon`'s module notes. ``ramp``: a
    :class:`~toonbake.ramps.Ramp`, a built-in name or texels
    (:func:`toonbake.ramps.as_ramp`)."""
    ramp = as_ramp(ramp)  # a bad ramp or light fails before the work
    light_list(light)
    view_vector(view)
    check_controls(
        specular=specular, rim=rim, shadow_color=shadow_color, specular_color=specular_color, rim_color=rim_color
    )
    prepared = prepare(
        pixels,
        edge_ramp=edge_ramp,
        filter=filter,
        silhouette=silhouette,
        edge_width=edge_width,
        edge_step=edge_step,
        edge_color=edge_color,
        seam_rings=seam_rings,
        despeckle=despeckle,
        merge_lines=merge_lines,
        line_mask=line_mask,
        jobs=jobs,
    )
    return shade_prepared(
        prepared,
        light,
        ramp=ramp,
        filter=filter,
        ndl=ndl,
        jobs=jobs,
        view=view,
        albedo=albedo,
        occlusion=occlusion,
        shadow_color=shadow_color,
        specular=specular,
        specular_color=specular_color,
        rim=rim,
        rim_color=rim_color,
    )


def detect_silhouette(pixels: np.ndarray, attributes: dict | None = None) -> bool:
    """Whether a normal map's alpha is a silhouette (billboard) rather than
    chart coverage (atlas).

    The ``toonbake:kind`` header attribute decides (``billboard`` or
    ``atlas``). Without it: a map with alpha-0 texels is a billboard when
    those texels all hold one RGB value (a cleared background), an atlas
    otherwise (padded gutters vary); a map with no alpha-0 texel has no
    silhouette to outline.
    """
    kind = str((attributes or {}).get(KIND_ATTRIBUTE, "")).strip().lower()
    if kind in ("billboard", "atlas"):
        return kind == "billboard"
    pixels = np.asarray(pixels)
    if pixels.ndim != 3 or pixels.shape[2] < 4:
        return False
    background = pixels[:, :, 3] == 0
    if not background.any() or background.all():
        return False
    rgb = pixels[:, :, :3][background]
    first = rgb[0]
    return bool(np.all((rgb == first) | (np.isnan(rgb) & np.isnan(first))))


# toonbake.shade(...) calls toonbake.api.shade (see toonbake/__init__.py, "Public API").
__import__("toonbake")._callable_stage(__name__)
