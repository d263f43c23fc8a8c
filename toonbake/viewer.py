"""``toonbake view``: one self-contained HTML page that shows the low mesh
shaded live by the paper's fragment program in WebGL2.

The page
    Raw WebGL2, every script and shader inline, every array and texture an
    inline base64 blob of zlib-compressed bytes (the page inflates them with
    the browser's ``DecompressionStream``): it makes no network request and
    works from ``file://``. Pass 1 (``glsl/mesh.vert``, ``glsl/mesh.frag``)
    draws the de-indexed mesh into four float buffers: the toon colour, the
    object-space position, the interpolated mesh normal and the face index.
    The colour is the shipped fragment program's (``glsl/toon.glsl``,
    spliced in at mesh.frag's include line): ``toon_smooth`` at the
    fragment's UV (``sampling="smooth"``, the default: eqs. 1-5 on 9
    alpha-weighted bilinear taps, what ``preview --shading fragment``
    computes per sample), or ``toon_texel`` at the texel under it
    (``"texel"``: ``shade``'s value there), with the view vector per
    fragment (perspective: ``normalize(eye - point)``; orthographic: the
    camera's direction), its textures and uniforms those of
    :func:`toonbake.live.inputs`. Without a map the interpolated mesh
    normal goes through the lights and the toon controls (``toon_colour``).
    ``glsl/outline.frag`` then runs preview's
    outline tests (:mod:`toonbake.outline`) on those buffers in three stages
    and composites the lines and the background.

Crease lines
    :func:`toonbake.outline.crease_edges` of the welded mesh (edges sharper
    than ``lines.crease_angle``) ship with every page, drawn when
    ``lines.creases`` is set or the page's toggle is on. Each edge is one
    instanced quad (``glsl/crease.vert``: WebGL lines are one pixel wide),
    its capsule of radius ``width / 2 + 0.5`` px projected with the current
    camera, so the lines follow the orbit and the zoom. ``glsl/crease.frag``
    gives preview's coverage ``clamp(w / 2 + 0.5 - d, 0, 1)`` at the pixel
    centre and tests the edge's point nearest to it against the mesh drawn
    at the pixel under that point: hidden where that face's plane lies in
    front of the point, along its ray, by more than ``CREASE_SLACK`` x R
    (preview: a ray to each piece's midpoint, the same slack). A plane
    test rather than a depth bias: the faces either side of an edge contain
    it at any slant, while an occluder in front stands well clear. The
    coverage is max-blended into its own target, and outline.frag's last
    stage takes its max with the outline coverage, as preview does.

Camera
    The initial camera is :func:`toonbake.camera.make_camera`'s, passed to
    the page as the matrices of :func:`camera_matrices`, which project every
    point to the pixel :meth:`toonbake.camera.Camera.project` gives it.
    Dragging orbits (the same view basis, :func:`toonbake.camera.view_basis`,
    recomputed in JS), the wheel zooms (orthographic: the framed extent;
    perspective: the eye distance), shift-drag and the sliders move the
    light (azimuth and elevation about the mesh's up axis).

Differences from ``preview --shading fragment``
    With ``smooth`` sampling the arithmetic is preview's (float32 on the GPU
    against numpy's float64 tap positions; tests/test_glsl.py: identical at
    random UVs); the page matches preview on 99.98% of the covered pixels
    within 4/255 (tests/test_view.py). What is left: one sample per pixel
    (as preview's default ``--samples 1``), the GPU's rasterisation and
    interpolated UVs instead of Embree's rays (the two disagree on pixels a
    triangle edge crosses at their centre); the outline's speck filter
    (8-connected groups of fewer than 4 normal marks are dropped) is a
    count of marks in each mark's 7 x 7 window. Crease lines: >= 99.9% of
    preview's dark line pixels are dark in the page and the page's are all
    within a pixel of preview's (tests/test_view.py: a baked cube in both
    projections, two cubes, one hiding the other's edges, and after orbiting).
    ``texel`` sampling shows texel steps in band edges and lines when
    magnified (98.8% within 4/255).

Bytes are deterministic: fixed JSON key order, fixed zlib level, no time
stamps.
"""

from __future__ import annotations

import base64
import json
import math
import zlib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from toonbake import outline as outline_module
from toonbake.camera import Camera
from toonbake.conventions import up_axis, up_frame
from toonbake.errors import OptionError
from toonbake.meshio import Mesh
from toonbake.outline import Lines
from toonbake.ramps import Ramp
from toonbake.toon import Style, light_list

#: How the page samples the normal map per fragment (build_page's ``sampling``).
SAMPLINGS = ("smooth", "texel")

#: Crease lines: an edge point is hidden where the mesh at the pixel under it
#: lies in front of it by more than this fraction of the framing radius
#: (preview's slack, :func:`toonbake.outline.visible_creases`).
CREASE_SLACK = 1e-3

#: Face tables are laid out in rows of this many texels.
FACE_TABLE_WIDTH = 2048


def _asset(folder: str, name: str) -> str:
    """A text file shipped in ``toonbake/FOLDER`` (package data)."""
    return resources.files("toonbake").joinpath(folder, name).read_text(encoding="utf-8")


def shader_sources() -> dict:
    """The page's GLSL ES 3.00 sources: ``vert``, ``frag`` (mesh.frag with
    the shipped toon.glsl at its include line, as
    :func:`toonbake.live.fragment_source` does for quad.frag), ``quad``,
    ``outline``, ``crease_vert``, ``crease_frag``."""
    from toonbake import live

    frag = _asset("glsl", "mesh.frag")
    if live.INCLUDE not in frag:
        raise RuntimeError("mesh.frag lost its include marker")
    return {
        "vert": _asset("glsl", "mesh.vert"),
        "frag": frag.replace(live.INCLUDE, live.source("toon.glsl")),
        "quad": _asset("viewer_assets", "quad.vert"),
        "outline": _asset("glsl", "outline.frag"),
        "crease_vert": _asset("glsl", "crease.vert"),
        "crease_frag": _asset("glsl", "crease.frag"),
    }


def camera_matrices(camera: Camera, *, zoom: float = 1.0) -> dict:
    """The camera as WebGL matrices: ``view`` and ``projection`` (16 floats
    each, column-major), ``eye`` and ``direction`` (3 floats).

    Orthographic: eye ``2 R`` in front of the centre (as preview's rays
    start), extent ``half_extent`` across the shorter side. Perspective:
    eye at ``camera.distance``, ``fov`` across the shorter side. Depth range
    ``distance -+ 1.05 R``. NDC maps to the pixels of :meth:`Camera.project`.
    """
    frame = camera.frame
    w, h = camera.width, camera.height
    m = min(w, h)
    radius = frame.radius
    d, right, up = frame.direction, frame.right, frame.up
    perspective = camera.projection == "perspective"
    distance = camera.distance * zoom if perspective else 2.0 * radius
    eye = frame.centre + distance * d
    view = np.eye(4)
    view[0, :3], view[1, :3], view[2, :3] = right, up, d
    view[:3, 3] = -view[:3, :3] @ eye
    proj = np.zeros((4, 4))
    if perspective:
        f = 1.0 / math.tan(math.radians(camera.fov) / 2.0)
        near, far = max(distance - 1.05 * radius, 0.001 * distance), distance + 1.05 * radius
        proj[0, 0], proj[1, 1] = f * m / w, f * m / h
        proj[2, 2], proj[2, 3], proj[3, 2] = (far + near) / (near - far), 2.0 * far * near / (near - far), -1.0
    else:
        half = frame.half_extent * zoom
        near, far = distance - 1.05 * radius, distance + 1.05 * radius
        proj[0, 0], proj[1, 1] = m / (w * half), m / (h * half)
        proj[2, 2], proj[2, 3], proj[3, 3] = -2.0 / (far - near), -(far + near) / (far - near), 1.0

    def flat(a):
        return (
            [float(x) + 0.0 for x in np.asarray(a, dtype=np.float64).T.reshape(-1)]
            if np.ndim(a) == 2
            else [float(x) + 0.0 for x in a]
        )

    return {"view": flat(view), "projection": flat(proj), "eye": flat(eye), "direction": flat(d)}


def project(matrices: dict, points: np.ndarray, width: int, height: int) -> np.ndarray:
    """Object-space points ``(N, 3)`` to pixel coordinates ``(N, 2)`` (x right,
    y down) through :func:`camera_matrices`' matrices, as the GPU maps them."""
    view = np.asarray(matrices["view"]).reshape(4, 4).T
    proj = np.asarray(matrices["projection"]).reshape(4, 4).T
    p = np.c_[np.asarray(points, np.float64), np.ones(len(points))] @ (proj @ view).T
    ndc = p[:, :2] / p[:, 3:4]
    return np.stack([(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height], axis=1)


def _blob(array: np.ndarray) -> str:
    return base64.b64encode(zlib.compress(np.ascontiguousarray(array).tobytes(), 6)).decode("ascii")


def _rgba(values: np.ndarray, width: int) -> np.ndarray:
    """A ramp ``(n, 1|3)`` as one RGBA row of ``width`` texels (padded with its last)."""
    v = np.asarray(values, np.float32)
    if v.shape[1] == 1:
        v = np.repeat(v, 3, axis=1)
    row = np.ones((width, 4), np.float32)
    row[: len(v), :3] = v
    row[len(v) :, :3] = v[-1]
    return row


def _face_table(values: np.ndarray, dtype) -> tuple[np.ndarray, int, int]:
    count = len(values)
    width = max(1, min(count, FACE_TABLE_WIDTH))
    height = max(1, -(-count // width))
    table = np.zeros((height * width, 4), dtype)
    table[:count, : values.shape[1]] = values
    return table, width, height


@dataclass(frozen=True)
class Page:
    """The page's text (``html``, UTF-8) and what it holds (``summary``)."""

    html: str
    summary: dict


def build_page(
    mesh: Mesh,
    camera: Camera,
    style: Style,
    light,
    *,
    ramps: list[Ramp],
    corner_normals: np.ndarray,
    toon: dict | None = None,
    normal_map: np.ndarray | None = None,
    silhouette: bool = False,
    lines: Lines = Lines(),
    background=None,
    up: str = "y",
    title: str = "toonbake view",
    sampling: str = "smooth",
) -> Page:
    """The viewer page of ``mesh`` (with UVs when ``normal_map`` is given).

    camera : preview's camera (the initial view); style : preview's
    shading options (``style.ramp`` is ignored: ``ramps`` lists the picker's
    shade ramps, the first shown); light : one ``(x, y, z[, intensity])``
    in object space or a list of up to 4 (:func:`toonbake.toon.light_list`;
    the page moves the first); toon : the toon controls,
    :func:`toonbake.live.inputs`' keywords (shadow_color, specular,
    specular_color, rim, rim_color, albedo, occlusion);
    corner_normals : (F, 3, 3) float32 the mesh's normals per corner;
    normal_map : (h, w, 3|4) float32 encoded, as read; background : RGB display
    values or None (transparent); sampling : ``smooth`` (toon.glsl's
    ``toon_smooth`` per fragment, as ``preview --shading fragment``) or
    ``texel`` (``toon_texel`` at the texel under it, as ``shade``).
    """
    from toonbake.geometry import face_normals, weld

    up = up_axis(up)
    if not ramps:
        raise OptionError("ramp", "the page needs at least one shade ramp")
    if sampling not in SAMPLINGS:
        raise OptionError("sampling", f"{sampling!r} is not one of {', '.join(SAMPLINGS)}")
    faces = np.asarray(mesh.faces, np.int64)
    count = len(faces)
    if count == 0:
        raise OptionError("mesh", "has no faces")
    corners = mesh.vertices[faces].astype(np.float32)
    if mesh.uvs is not None:
        uvs = mesh.uvs[faces].astype(np.float32)
    else:
        uvs = np.zeros((count, 3, 2), np.float32)
    unique, index = weld(mesh.vertices)
    welded = index[faces]
    fn = face_normals(unique, welded)
    fn = fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300)
    normal_table, face_width, face_height = _face_table(fn.astype(np.float32), np.float32)
    id_table, _, _ = _face_table(welded.astype(np.int32), np.int32)

    blobs = {
        "position": corners.reshape(-1),
        "uv": uvs.reshape(-1),
        "normal": np.asarray(corner_normals, np.float32).reshape(-1),
        "face": np.repeat(np.arange(count, dtype=np.float32), 3),
        "face_normals": normal_table,
        "face_ids": id_table,
        # Always shipped, so the page's toggle can show them; lines.creases
        # only says whether the first frame does.
        "creases": outline_module.crease_edges(mesh.vertices, faces, lines.crease_angle).astype(np.float32).reshape(-1),
    }
    from toonbake import live, ramps as ramp_module

    textures = {}
    if normal_map is not None:
        pixels = np.asarray(normal_map, np.float32)
        map_size = [int(pixels.shape[1]), int(pixels.shape[0])]
    else:
        # No map: the mesh's own normals are shaded (mesh.frag); the
        # program still wants its uniforms and a texture to bind.
        pixels = np.full((1, 1, 4), (0.5, 0.5, 1.0, 1.0), np.float32)
        map_size = None
    directions, intensities = light_list(light)  # one light or several, with or without intensities
    lights = [tuple(d) + (float(i),) for d, i in zip(directions, intensities)]
    state = live.inputs(pixels, style, lights, silhouette=silhouette, **(toon or {}))
    for name, texture in state.textures.items():
        if name == "u_ramp":
            continue
        texture = np.nan_to_num(np.asarray(texture, np.float32))
        halved = texture.astype(np.float16)
        exact = np.array_equal(halved.astype(np.float32), texture)  # EXR maps are half already
        blobs[name] = halved if exact else texture
        textures[name] = [int(texture.shape[1]), int(texture.shape[0]), "half" if exact else "float"]
    for k, ramp in enumerate(ramps):
        table = live.ramp_texture(ramp, style.edge_ramp)
        blobs[f"ramp{k}"] = table
        textures[f"ramp{k}"] = [int(table.shape[1]), int(table.shape[0]), "float"]
    uniforms = {name: list(value) for name, value in state.uniforms.items() if name not in ("u_view",)}
    uniforms["u_smooth"] = ["1i", int(sampling == "smooth")]
    step = state.uniforms["u_edge_step"][1]

    config = {
        "width": camera.width,
        "height": camera.height,
        "faces": count,
        "face_width": face_width,
        "face_height": face_height,
        "up": up,
        "axes": dict(zip("RUF", ([float(c) for c in axis] for axis in up_frame(up)))),
        "projection": camera.projection,
        "fov": camera.fov,
        "camera": {
            "azimuth": camera.view.azimuth,
            "elevation": camera.view.elevation,
            "centre": [float(c) + 0.0 for c in camera.frame.centre],
            "radius": float(camera.frame.radius),
            "half_extent": float(camera.frame.half_extent),
            "distance": float(camera.distance)
            if camera.projection == "perspective"
            else 2.0 * float(camera.frame.radius),
        },
        "matrices": camera_matrices(camera),
        "light": [float(x) + 0.0 for x in directions[0]],
        "ramps": [
            {"name": r.name, "size": r.size, "ndl": ramp_module.NDL_MAPPINGS.index(style.ndl or r.ndl)} for r in ramps
        ],
        "textures": textures,
        "uniforms": uniforms,
        "has_edge_ramp": style.edge_ramp is not None and normal_map is not None,
        "edge_step": float(step),
        "map": map_size,
        "outline": bool(lines.outline),
        "lines": {
            "width": float(lines.width),
            "color": [float(c) for c in lines.color],
            "tolerance": outline_module.DEPTH_TOLERANCE * float(camera.frame.radius),
            "threshold": outline_module.NORMAL_THRESHOLD,
            "min_marks": outline_module.MIN_NORMAL_MARKS,
        },
        "creases": {
            "count": len(blobs["creases"]) // 6,
            "on": bool(lines.creases),
            "angle": float(lines.crease_angle),
            # preview's slack for its ray test (_visible_creases)
            "slack": CREASE_SLACK * float(camera.frame.radius),
        },
        "background": None if background is None else [float(c) for c in background],
    }
    html = _template(title, config, shader_sources(), blobs)
    summary = {
        "faces": count,
        "crease_edges": len(blobs["creases"]) // 6,
        "normal_map": map_size,
        "ramps": [r.name for r in ramps],
        "toon_program": "toonbake/glsl/toon.glsl",
        "bytes": len(html.encode("utf-8")),
    }
    return Page(html, summary)


def _script_json(value) -> str:
    # "</" would end the <script> element early.
    return json.dumps(value, sort_keys=True, separators=(",", ":")).replace("</", "<\\/")


def _template(title: str, config: dict, shaders: dict, blobs: dict) -> str:
    import html as html_escape

    script = _asset("viewer_assets", "viewer.js")
    blob_tags = "\n".join(
        f'<script type="application/octet-stream" id="blob-{name}">{_blob(blobs[name])}</script>'
        for name in sorted(blobs)
    )
    w, h = config["width"], config["height"]
    checker = (
        ""
        if config["background"] is not None
        else "background:repeating-conic-gradient(#ccc 0 25%,#fff 0 50%) 0 0/16px 16px;"
    )
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8">
<!-- no request leaves the page (unsafe-eval: for test drivers that evaluate strings) -->
<meta http-equiv="Content-Security-Policy" content="default-src 'none'; script-src 'unsafe-inline' 'unsafe-eval'; style-src 'unsafe-inline'; img-src data:; connect-src data: blob:">
<title>{html_escape.escape(title)}</title>
<style>
body{{margin:0;font:13px system-ui,sans-serif;background:#f4f4f4;color:#222}}
#view{{display:block;width:{w}px;height:{h}px;cursor:grab;touch-action:none;{checker}}}
#controls{{display:flex;flex-wrap:wrap;gap:6px 16px;padding:6px 8px;align-items:center}}
#error{{color:#b00;padding:0 8px}}
</style></head>
<body>
<canvas id="view" width="{w}" height="{h}"></canvas>
<div id="controls">
<label>ramp <select id="ramp"></select></label>
<label>light azimuth <input id="light-az" type="range" min="0" max="360" step="0.5"> <span id="light-az-value"></span></label>
<label>light elevation <input id="light-el" type="range" min="-90" max="90" step="0.5"> <span id="light-el-value"></span></label>
<label><input id="edges" type="checkbox"> edges</label>
<label><input id="outlines" type="checkbox"> outlines</label>
<label><input id="creases" type="checkbox"> crease lines</label>
<span>drag: orbit &middot; wheel: zoom &middot; shift-drag: light</span>
</div>
<div id="error"></div>
<script type="application/json" id="config">{_script_json(config)}</script>
<script type="application/json" id="shaders">{_script_json(shaders)}</script>
{blob_tags}
<script>
{script}
</script>
</body></html>
"""
