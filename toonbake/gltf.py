"""glTF 2.0 binary (GLB) export of a textured low mesh: the one module that
writes glTF.

Why a writer of our own (``struct`` + ``json``) and not trimesh's exporter:
the texture must be embedded as the *exact bytes* of the file ``shade``
wrote (trimesh re-encodes images through Pillow), the material must carry
``KHR_materials_unlit`` and the normal map a clearly named entry of its own
(trimesh writes neither), and the file must be byte-identical between runs
(sorted keys, no generator timestamps or library versions but toonbake's).
The format is small enough that writing it is a page of code.

What the file holds
    One scene, one node, one mesh with one triangle primitive:
    ``POSITION`` (float32, with the min/max glTF requires), ``NORMAL``
    (float32 unit), ``TEXCOORD_0`` (float32, ``v' = 1 - v``: glTF's ``v``
    points down, OBJ's up; see :mod:`toonbake.conventions`) and indices
    (uint16 when they fit, else uint32). Positions and normals are in the
    mesh file's own axes, exactly; another up axis than y adds a node
    rotation taking its up frame (R, U, F) (:mod:`toonbake.conventions`,
    "Up axes") to glTF's (+x, +y, +z), so the mesh stands up in glTF's y-up
    world facing +z (the data, and so the object-space normal map, are
    unchanged): -90 degrees about x for z, +90 for -z, 180 for -y, +-90
    about z for +x and -x.

    The material's ``pbrMetallicRoughness.baseColorTexture`` is the toon
    atlas (PNG or JPEG bytes as given; glTF reads base colour as sRGB, which
    is what ``shade`` writes), with ``KHR_materials_unlit`` (listed in
    ``extensionsUsed``, not required: a viewer without it falls back to the
    PBR material, set to metallic 0, roughness 1). The sampler is bilinear,
    clamp to edge. ``alphaMode`` defaults to ``OPAQUE``: a toon atlas's
    alpha is chart *coverage* (0 in the padded gutters), not transparency;
    blending on it would show seams at every chart border.

The optional object-space normal map
    glTF's ``material.normalTexture`` is a *tangent-space* normal map; an
    object-space map there would be shaded wrongly by every viewer. It is
    therefore never put there. It is embedded as a second image and texture
    and named in ``material.extras.toonbake.objectSpaceNormalTexture``
    (``{"index": texture, "texCoord": 0}``, with the encoding spelled out),
    which viewers ignore and toonbake-aware tools can find.

The tangent-space normal map (``normal_texture`` + ``tangents``)
    glTF's own ``material.normalTexture``: RGB = (n + 1) / 2 in the
    MikkTSpace basis of the low mesh, green up (+Y towards the image's top),
    with the mesh's ``TANGENT`` attribute (float32 VEC4: unit xyz, w = +-1).
    glTF defines the bitangent as ``cross(normal, tangent.xyz) * w``, and
    its texture space has +v' down (``v' = 1 - v``). MikkTSpace run on the
    OBJ's v-up UVs gives a tangent along +u and ``B = sign * cross(N, T)``
    along +v, i.e. towards the image's *top*, which is what a green-up map
    and glTF's ``cross(N, T) * w`` mean: so ``w`` is MikkTSpace's sign of the
    OBJ's UVs, unchanged (an engine recomputing MikkTSpace on the flipped
    v' would get the opposite sign, and flips green back; see the tests'
    round trips through our reconstruction and three.js). The map comes from
    ``bake --maps tangent`` (with ``NAME.low.tangents.txt``) or from the
    object-space map by :func:`object_to_tangent_map`.

Materials
    ``unlit`` (default): the atlas is the colour, ``KHR_materials_unlit``.
    ``pbr``: the same base colour texture lit by the engine (metallic 0,
    roughness 1), so a normal texture changes the shading; engines' toon
    shaders take base colour and normal texture from it.
    ``mtoon``: the ``VRMC_materials_mtoon`` extension (VRM 1.0 MToon,
    specVersion ``"1.0"``, listed in ``extensionsUsed``, not required: the
    fallback is the PBR material) with the parameters of an :class:`MToon`
    (:func:`mtoon_from_ramp`). The texture is the base colour texture and
    also the ``shadeMultiplyTexture``; ``baseColorFactor`` is the ramp's lit
    end and ``shadeColorFactor`` its dark end, both linear as glTF's colour
    factors are (toonbake's ramps hold display values). A tangent-space
    normal texture, when given, is the material's ``normalTexture``, which
    MToon shades with.

MToon's shading and toonbake's ramp
    MToon (spec and three-vrm alike) shades one light as
    ``s = linearstep(-1 + k, 1 - k, N.L + shift)``, ``C = mix(shade, lit, s)``
    with ``k`` = shadingToonyFactor and ``shift`` = shadingShiftFactor: a
    single transition centred on ``N.L = -shift``, ``2 - 2k`` wide in N.L.
    toonbake's ramp is sampled at ``t = clamp(N.L, 0, 1)`` (or
    ``(1 + N.L) / 2`` for the ``half`` mapping). On an n-texel ramp, ``t0``
    is where the ramp first leaves its dark end (the first texel that
    differs from texel 0, ``i / n``) and ``t1`` where its lit end begins
    (the first texel of the final run equal to texel n - 1); the transition
    is ``[t0, t1]`` plus one texel (a nearest-filtered hard step has no
    width, and ``k = 1`` would divide by zero: one texel is the sharpest
    band the ramp itself resolves). In N.L (``a = t``, or ``a = 2t - 1``
    for ``half``, widths doubled): ``shift = -(a0 + a1) / 2`` and
    ``k = 1 - (a1 - a0 + 1/n') / 2``, clamped to [-1, 1] and [0, 1]. So
    two-tone (step at t = 1/1024) gives shift = -1/1024 and k = 1 - 1/2048,
    the terminator where toonbake's is; three-tone's mid band becomes the
    gradient between its shadow and lit bands (shift -0.2505, k 0.75);
    cool-warm (half) gives shift ~ 0 and k ~ 0, i.e. ``s = (1 + N.L) / 2``,
    Gooch's blend (in linear light rather than display values). MToon mixes
    two colours only: the ramp's inner texels are not kept.

    ``--shadow-color S`` multiplies the dark end (toonbake applies it where
    N.L <= 0, i.e. on the dark band). ``--rim W``: MToon's parametric rim is
    ``color * pow(saturate(1 - N.V + lift), p)``, added to the colour;
    ``lift = W`` makes it exactly the rim colour where ``N.V <= W`` (as
    toonbake's band) and ``p`` (:data:`RIM_POWER`) lets it fall to half at
    ``N.V = W + 0.05``; ``rimLightingMixFactor = 0`` because toonbake's rim is
    painted, not lit. Outlines (``outline_width``) are MToon's inverted-hull
    outlines, ``worldCoordinates`` (mesh units) or ``screenCoordinates``
    (the spec's ratio of the screen height), with ``outlineLightingMixFactor
    = 0`` (a painted line colour, as toonbake's). The paper's normal-map
    edge lines (eq. 1-2, 4) have no MToon counterpart: bake them into the
    texture if wanted.
"""

from __future__ import annotations

import json
import math
import os
import struct
from dataclasses import dataclass

import numpy as np

from toonbake.conventions import up_axis
from toonbake.errors import ImageError, MeshError, OptionError
from toonbake.meshio import Mesh

ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
MATERIALS = ("unlit", "pbr", "mtoon")
#: MToon's outlineWidthMode values toonbake writes (the spec's ``none`` is no outline).
OUTLINE_MODES = ("worldCoordinates", "screenCoordinates")
MTOON = "VRMC_materials_mtoon"
#: The rim's fresnel power: pow(1 - 0.05, p) = 1/2, so the rim falls to half
#: strength 0.05 in N.V beyond toonbake's hard band edge.
RIM_POWER = math.log(0.5) / math.log(0.95)

_GLB_MAGIC = 0x46546C67  # "glTF"
_CHUNK_JSON = 0x4E4F534A  # "JSON"
_CHUNK_BIN = 0x004E4942  # "BIN\0"
_FLOAT, _UINT16, _UINT32 = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071
_TRIANGLES = 4
_MIME = {b"\x89PNG\r\n\x1a\n": "image/png", b"\xff\xd8\xff": "image/jpeg"}
_H = math.sqrt(0.5)
#: Node rotations (x, y, z, w) taking each up frame (R, U, F) to glTF's
#: (+x, +y, +z); y needs none. Literal values: quarter turns are exact.
UP_ROTATIONS = {
    "z": [-_H, 0.0, 0.0, _H],  # -90 deg about x
    "-z": [_H, 0.0, 0.0, _H],  # +90 deg about x
    "-y": [1.0, 0.0, 0.0, 0.0],  # 180 deg about x
    "+x": [0.0, 0.0, _H, _H],  # +90 deg about z
    "-x": [0.0, 0.0, -_H, _H],  # -90 deg about z
}

OBJECT_SPACE_NOTE = (
    "object-space normal map: RGB = (N + 1) / 2 in the mesh data's own axes (before node transforms), "
    "stored linear; not a glTF tangent-space normalTexture"
)


def image_mime(data: bytes, *, source: str = "image") -> str:
    """``image/png`` or ``image/jpeg`` from the file's signature; ImageError
    naming ``source`` for anything else (glTF embeds only those two)."""
    for magic, mime in _MIME.items():
        if data.startswith(magic):
            return mime
    raise ImageError(f"{source}: not a PNG or JPEG file (glTF embeds only those)")


class _Buffer:
    """The BIN chunk, built view by view (each 4-byte aligned)."""

    def __init__(self) -> None:
        self.parts: list[bytes] = []
        self.length = 0
        self.views: list[dict] = []

    def add(self, data: bytes, target: int | None = None) -> int:
        pad = (-self.length) % 4
        if pad:
            self.parts.append(b"\0" * pad)
            self.length += pad
        view = {"buffer": 0, "byteOffset": self.length, "byteLength": len(data)}
        if target is not None:
            view["target"] = target
        self.parts.append(data)
        self.length += len(data)
        self.views.append(view)
        return len(self.views) - 1

    def bytes(self) -> bytes:
        data = b"".join(self.parts)
        return data + b"\0" * ((-len(data)) % 4)


def _floats(values: np.ndarray) -> list[float]:
    return [float(x) + 0.0 for x in values]


def _round(x: float) -> float:
    # 7 decimals: well inside float32 (what engines keep) and short, stable JSON.
    return round(float(x), 7) + 0.0


def _rgb(values) -> list[float]:
    return [_round(c) for c in np.asarray(values, dtype=np.float64).reshape(3)]


@dataclass(frozen=True)
class MToon:
    """The ``VRMC_materials_mtoon`` parameters toonbake writes (see the
    module notes). Colours are *linear* RGB 3-tuples in [0, 1], as glTF's
    factors; ``rim_color``/``rim_lift``/``rim_power`` go together (None:
    no rim), as do ``outline_mode``/``outline_width``/``outline_color``
    (None: no outline)."""

    lit_color: tuple
    shade_color: tuple
    shading_shift: float
    shading_toony: float
    rim_color: tuple | None = None
    rim_lift: float = 0.0
    rim_power: float = RIM_POWER
    outline_mode: str | None = None
    outline_width: float = 0.0
    outline_color: tuple = (0.0, 0.0, 0.0)

    def extension(self, texture: int) -> dict:
        """The material's ``VRMC_materials_mtoon`` object; ``texture`` is the
        base colour texture's index (reused as shadeMultiplyTexture)."""
        ext = {
            "specVersion": "1.0",
            "shadeColorFactor": _rgb(self.shade_color),
            "shadeMultiplyTexture": {"index": texture, "texCoord": 0},
            "shadingShiftFactor": _round(self.shading_shift),
            "shadingToonyFactor": _round(self.shading_toony),
        }
        if self.rim_color is not None:
            ext.update(
                parametricRimColorFactor=_rgb(self.rim_color),
                parametricRimLiftFactor=_round(self.rim_lift),
                parametricRimFresnelPowerFactor=_round(self.rim_power),
                rimLightingMixFactor=0.0,
            )
        if self.outline_mode is not None:
            ext.update(
                outlineWidthMode=self.outline_mode,
                outlineWidthFactor=_round(self.outline_width),
                outlineColorFactor=_rgb(self.outline_color),
                outlineLightingMixFactor=0.0,
            )
        return ext


def ramp_terminator(ramp) -> tuple[float, float]:
    """``(shadingShiftFactor, shadingToonyFactor)`` of a
    :class:`toonbake.ramps.Ramp` (its ``ndl`` mapping included): MToon's one
    transition over the ramp's, from where it leaves its dark end to where
    its lit end begins, plus one texel (module notes)."""
    values = np.asarray(ramp.values)
    n = len(values)
    differs = np.flatnonzero(np.any(values != values[0], axis=1))
    if len(differs) == 0:
        return 0.0, 0.9  # one colour: shade = lit, any band does; MToon's default toony
    t0 = differs[0] / n
    t1 = (np.flatnonzero(np.any(values != values[-1], axis=1))[-1] + 1) / n
    width = t1 - t0 + 1.0 / n
    if ramp.ndl == "half":
        a0, a1, width = 2 * t0 - 1, 2 * t1 - 1, 2 * width
    else:
        a0, a1 = t0, t1
    shift = min(1.0, max(-1.0, -(a0 + a1) / 2))
    toony = min(1.0, max(0.0, 1.0 - width / 2))
    return shift, toony


def mtoon_from_ramp(
    ramp,
    *,
    shadow_color=None,
    rim: float | None = None,
    rim_color=(1.0, 1.0, 1.0),
    outline_mode: str | None = None,
    outline_width: float | None = None,
    outline_color=(0.0, 0.0, 0.0),
) -> MToon:
    """The :class:`MToon` of a toonbake shade ramp and toon controls, all
    colours *display* values as toonbake's options take them (converted to
    linear here): lit = the ramp's last texel, shade = its first (times
    ``shadow_color``), shift and toony by :func:`ramp_terminator`; ``rim``
    W in (0, 1] with ``rim_color``; ``outline_mode`` (one of
    :data:`OUTLINE_MODES`) with ``outline_width`` > 0 and ``outline_color``."""
    from toonbake.imageio import srgb_to_linear

    values = np.asarray(ramp.values, dtype=np.float32)
    if values.shape[1] != 3:
        raise OptionError("ramp", "a shade ramp has RGB texels")
    dark = values[0]
    if shadow_color is not None:
        dark = dark * np.asarray(shadow_color, np.float32)
    shift, toony = ramp_terminator(ramp)
    if rim is not None and not (0.0 < float(rim) <= 1.0):
        raise OptionError("rim", f"must be in (0, 1], not {float(rim):g}")
    if outline_mode is not None and outline_mode not in OUTLINE_MODES:
        raise OptionError("outline_mode", f"{outline_mode!r} is not one of {', '.join(OUTLINE_MODES)}")
    if (outline_mode is None) != (outline_width is None):
        raise ValueError("outline_mode and outline_width go together")
    if outline_width is not None and not (math.isfinite(outline_width) and outline_width > 0):
        raise OptionError("outline_width", f"must be > 0, not {outline_width:g}")
    linear = lambda c: tuple(float(x) for x in srgb_to_linear(np.asarray(c, np.float32)))  # noqa: E731
    return MToon(
        lit_color=linear(values[-1]),
        shade_color=linear(dark),
        shading_shift=shift,
        shading_toony=toony,
        rim_color=None if rim is None else linear(rim_color),
        rim_lift=0.0 if rim is None else float(rim),
        outline_mode=outline_mode,
        outline_width=0.0 if outline_width is None else float(outline_width),
        outline_color=linear(outline_color),
    )


def glb_bytes(
    mesh: Mesh,
    texture: bytes,
    *,
    normal_map: bytes | None = None,
    normal_texture: bytes | None = None,
    tangents: np.ndarray | None = None,
    material: str = "unlit",
    mtoon: MToon | None = None,
    name: str = "toonbake",
    alpha_mode: str = "OPAQUE",
    alpha_cutoff: float = 0.5,
    up: str = "y",
    double_sided: bool = False,
    generator: str = "toonbake",
) -> bytes:
    """The GLB file of ``mesh`` (with UVs; normals computed where it has
    none) textured with the image bytes ``texture``. See the module notes.

    ``normal_map``: an object-space map's bytes, kept in the material's
    extras. ``normal_texture`` with ``tangents`` (V, 4) float (xyz unit,
    w = +-1; MikkTSpace of this mesh, as :func:`toonbake.tangent.vertex_tangents`):
    a tangent-space map as glTF's ``normalTexture`` and the ``TANGENT``
    attribute. ``material``: one of :data:`MATERIALS`; ``mtoon``: its
    parameters with ``material="mtoon"`` (default: those of the built-in
    two-tone ramp, :func:`mtoon_from_ramp`).
    """
    from toonbake.geometry import vertex_normals

    if mesh.uvs is None:
        raise MeshError("the mesh has no texture coordinates (vt): export the low mesh the bake wrote (NAME.low.obj)")
    alpha_mode = alpha_mode.upper()
    if alpha_mode not in ALPHA_MODES:
        raise OptionError("alpha_mode", f"{alpha_mode!r} is not one of {', '.join(m.lower() for m in ALPHA_MODES)}")
    if not (math.isfinite(alpha_cutoff) and 0.0 <= alpha_cutoff <= 1.0):
        raise OptionError("alpha_cutoff", f"must be in [0, 1], not {alpha_cutoff:g}")
    up = up_axis(up)
    if material not in MATERIALS:
        raise OptionError("material", f"{material!r} is not one of {', '.join(MATERIALS)}")
    if mtoon is not None and material != "mtoon":
        raise ValueError("mtoon parameters go with material='mtoon'")
    if material == "mtoon" and mtoon is None:
        from toonbake.ramps import two_tone

        mtoon = mtoon_from_ramp(two_tone())
    if (normal_texture is None) != (tangents is None):
        raise ValueError("normal_texture and tangents go together")
    texture_mime = image_mime(texture, source="--texture")
    tangent_mime = image_mime(normal_texture, source="--normals") if normal_texture is not None else None
    if tangents is not None:
        tangents = check_tangents(tangents, len(mesh.vertices))
    normal_mime = image_mime(normal_map, source="--normal-map") if normal_map is not None else None

    positions = np.ascontiguousarray(mesh.vertices, dtype="<f4")
    normals = mesh.normals if mesh.normals is not None else vertex_normals(mesh.vertices, mesh.faces)
    normals = np.asarray(normals, dtype=np.float64)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    # A vertex with no normal (unused, or faces cancelling) gets +y: glTF
    # requires unit normals everywhere.
    normals = np.where(length > 1e-12, normals / np.where(length > 1e-12, length, 1.0), [0.0, 1.0, 0.0])
    normals = np.ascontiguousarray(normals, dtype="<f4")
    texcoords = np.empty((len(mesh.uvs), 2), dtype="<f4")
    texcoords[:, 0] = mesh.uvs[:, 0]
    texcoords[:, 1] = 1.0 - mesh.uvs[:, 1]
    faces = np.asarray(mesh.faces)
    index_type, index_dtype = (_UINT16, "<u2") if len(positions) <= 0xFFFF else (_UINT32, "<u4")
    indices = np.ascontiguousarray(faces.reshape(-1), dtype=index_dtype)

    buf = _Buffer()
    accessors = []

    def accessor(data: np.ndarray, kind: str, component: int, target: int, minmax: bool = False) -> int:
        view = buf.add(data.tobytes(), target)
        acc = {"bufferView": view, "byteOffset": 0, "componentType": component, "count": int(len(data)), "type": kind}
        if minmax:
            acc["min"], acc["max"] = _floats(data.min(axis=0)), _floats(data.max(axis=0))
        accessors.append(acc)
        return len(accessors) - 1

    attributes = {
        "POSITION": accessor(positions, "VEC3", _FLOAT, _ARRAY_BUFFER, minmax=True),
        "NORMAL": accessor(normals, "VEC3", _FLOAT, _ARRAY_BUFFER),
        "TEXCOORD_0": accessor(texcoords, "VEC2", _FLOAT, _ARRAY_BUFFER),
    }
    if tangents is not None:
        attributes["TANGENT"] = accessor(np.ascontiguousarray(tangents, dtype="<f4"), "VEC4", _FLOAT, _ARRAY_BUFFER)
    index_accessor = accessor(indices, "SCALAR", index_type, _ELEMENT_ARRAY_BUFFER)
    images = [{"bufferView": buf.add(texture), "mimeType": texture_mime, "name": "toon atlas"}]
    textures = [{"sampler": 0, "source": 0, "name": "toon atlas"}]
    mat = {
        "name": f"{name} toon",
        "pbrMetallicRoughness": {
            "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
            "baseColorTexture": {"index": 0, "texCoord": 0},
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        },
        "alphaMode": alpha_mode,
        "doubleSided": bool(double_sided),
    }
    if material == "unlit":
        mat["extensions"] = {"KHR_materials_unlit": {}}
    elif material == "mtoon":
        # No KHR_materials_unlit fallback: the PBR fallback at least keeps a lit and a dark side.
        mat["pbrMetallicRoughness"]["baseColorFactor"] = _rgb(mtoon.lit_color) + [1.0]
        mat["extensions"] = {MTOON: mtoon.extension(0)}
    if alpha_mode == "MASK":
        mat["alphaCutoff"] = float(alpha_cutoff)
    if normal_texture is not None:
        images.append(
            {"bufferView": buf.add(normal_texture), "mimeType": tangent_mime, "name": "tangent-space normal map"}
        )
        textures.append({"sampler": 0, "source": len(images) - 1, "name": "tangent-space normal map"})
        mat["normalTexture"] = {"index": len(textures) - 1, "texCoord": 0}
    if normal_map is not None:
        images.append({"bufferView": buf.add(normal_map), "mimeType": normal_mime, "name": "object-space normal map"})
        textures.append({"sampler": 0, "source": len(images) - 1, "name": "object-space normal map"})
        mat["extras"] = {
            "toonbake": {
                "objectSpaceNormalTexture": {"index": len(textures) - 1, "texCoord": 0},
                "objectSpaceNormalEncoding": OBJECT_SPACE_NOTE,
            }
        }
    node = {"mesh": 0, "name": name}
    if up in UP_ROTATIONS:
        node["rotation"] = UP_ROTATIONS[up]
    document = {
        "asset": {"version": "2.0", "generator": generator},
        "extensionsUsed": {"unlit": ["KHR_materials_unlit"], "mtoon": [MTOON]}.get(material),
        "scene": 0,
        "scenes": [{"nodes": [0], "name": name}],
        "nodes": [node],
        "meshes": [
            {
                "name": name,
                "primitives": [
                    {"attributes": attributes, "indices": index_accessor, "material": 0, "mode": _TRIANGLES}
                ],
            }
        ],
        "materials": [mat],
        "textures": textures,
        "images": images,
        "samplers": [
            {"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR, "wrapS": _CLAMP_TO_EDGE, "wrapT": _CLAMP_TO_EDGE}
        ],
        "accessors": accessors,
        "bufferViews": buf.views,
    }
    document = {k: v for k, v in document.items() if v is not None}
    binary = buf.bytes()
    document["buffers"] = [{"byteLength": len(binary)}]
    text = json.dumps(document, sort_keys=True, separators=(",", ":"), allow_nan=False).encode("utf-8")
    text += b" " * ((-len(text)) % 4)  # the JSON chunk is padded with spaces
    total = 12 + 8 + len(text) + 8 + len(binary)
    return b"".join(
        [
            struct.pack("<III", _GLB_MAGIC, 2, total),
            struct.pack("<II", len(text), _CHUNK_JSON),
            text,
            struct.pack("<II", len(binary), _CHUNK_BIN),
            binary,
        ]
    )


@dataclass(frozen=True)
class EmbeddedImage:
    """An image file to embed: its exact bytes, MIME type and size."""

    data: bytes
    mime: str
    width: int
    height: int
    channels: int
    bits: int


def read_embeddable(path: str | os.PathLike, *, option: str = "--texture", min_channels: int = 1) -> EmbeddedImage:
    """Read an image file to embed as it is: PNG or JPEG by signature, and
    decodable (a truncated file fails here, not in the viewer). ImageError
    naming ``option`` and the file otherwise."""
    from toonbake.imageio import read_image

    path = os.fspath(path)
    source = f"{option} {path}"
    if not os.path.isfile(path):
        raise ImageError(f"{source}: no such file")
    with open(path, "rb") as fh:
        data = fh.read()
    mime = image_mime(data, source=source)
    try:
        image = read_image(path)
    except ImageError as exc:
        raise ImageError(f"{option} {exc}") from None
    channels = image.pixels.shape[2]
    if channels < min_channels:
        raise ImageError(
            f"{source}: has {channels} channel{'s' if channels > 1 else ''}; a normal map needs RGB or RGBA"
        )
    return EmbeddedImage(data, mime, image.width, image.height, channels, image.bits)


def read_glb(data: bytes, *, source: str = "GLB data") -> tuple[dict, bytes]:
    """``(document, binary chunk)`` of GLB bytes (the BIN chunk is b"" when
    there is none). MeshError naming ``source`` if the container is malformed:
    header, chunk lengths past the end, chunk types, JSON that is not a UTF-8
    object."""
    if len(data) < 20:
        raise MeshError(f"{source}: too short for a GLB file ({len(data)} bytes)")
    magic, version, total = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC or version != 2:
        raise MeshError(f"{source}: not a glTF 2.0 binary (GLB)")
    if total != len(data):
        raise MeshError(f"{source}: the GLB header says {total} bytes, the file has {len(data)}")
    length, kind = struct.unpack_from("<II", data, 12)
    if kind != _CHUNK_JSON:
        raise MeshError(f"{source}: the first GLB chunk is not JSON")
    if 20 + length > len(data):
        raise MeshError(f"{source}: the JSON chunk's length ({length}) runs past the end of the file")
    try:
        document = json.loads(data[20 : 20 + length].decode("utf-8"))
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise MeshError(f"{source}: the JSON chunk is not valid JSON ({exc})") from None
    if not isinstance(document, dict):
        raise MeshError(f"{source}: the JSON chunk is not a glTF document (a JSON object)")
    binary = b""
    offset = 20 + length + (-length % 4)  # chunks start 4-byte aligned
    if offset + 8 <= len(data):
        length, kind = struct.unpack_from("<II", data, offset)
        if kind != _CHUNK_BIN:
            raise MeshError(f"{source}: the second GLB chunk is not BIN")
        if offset + 8 + length > len(data):
            raise MeshError(f"{source}: the BIN chunk's length ({length}) runs past the end of the file")
        binary = data[offset + 8 : offset + 8 + length]
    return document, binary


_COMPONENT_BYTES = {5120: 1, 5121: 1, 5122: 2, 5123: 2, 5125: 4, 5126: 4}
_TYPE_WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4, "MAT2": 4, "MAT3": 9, "MAT4": 16}


def check_document(document: dict, binary: bytes, *, source: str = "GLB data") -> None:
    """MeshError naming ``source`` unless every reference a mesh loader
    follows is in range: the indices between scenes, nodes, meshes,
    accessors, buffer views, buffers, materials, textures and images, and
    each accessor's bytes within its view and each view within the BIN chunk.
    (Only what reading needs; glTF-Validator checks the rest.)"""

    def items(key: str) -> list:
        value = document.get(key, [])
        if not isinstance(value, list) or not all(isinstance(v, dict) for v in value):
            raise MeshError(f"{source}: glTF '{key}' is not a list of objects")
        return value

    def integer(value, where: str, *, low: int = 0, high: int | None = None) -> int:
        if isinstance(value, bool) or not isinstance(value, int) or value < low or (high is not None and value >= high):
            limit = f" in [{low}, {high})" if high is not None else f" >= {low}"
            raise MeshError(f"{source}: glTF {where} is {json.dumps(value)}, not an integer{limit}")
        return value

    tables = {
        key: items(key)
        for key in (
            "scenes",
            "nodes",
            "meshes",
            "accessors",
            "bufferViews",
            "buffers",
            "materials",
            "textures",
            "images",
            "samplers",
        )
    }

    def ref(value, key: str, where: str) -> int:
        return integer(value, where, high=len(tables[key]))

    if "scene" in document:
        ref(document["scene"], "scenes", "'scene'")
    for i, scene in enumerate(tables["scenes"]):
        for node in scene.get("nodes", []):
            ref(node, "nodes", f"scenes[{i}].nodes")
    for i, node in enumerate(tables["nodes"]):
        if "mesh" in node:
            ref(node["mesh"], "meshes", f"nodes[{i}].mesh")
        for child in node.get("children", []):
            ref(child, "nodes", f"nodes[{i}].children")
    for i, mesh in enumerate(tables["meshes"]):
        primitives = mesh.get("primitives")
        if not isinstance(primitives, list) or not all(isinstance(p, dict) for p in primitives):
            raise MeshError(f"{source}: glTF meshes[{i}].primitives is not a list of objects")
        for j, prim in enumerate(primitives):
            where = f"meshes[{i}].primitives[{j}]"
            attributes = prim.get("attributes")
            if not isinstance(attributes, dict) or "POSITION" not in attributes:
                raise MeshError(f"{source}: glTF {where} has no POSITION attribute")
            for name, accessor in attributes.items():
                ref(accessor, "accessors", f"{where}.attributes.{name}")
            if "indices" in prim:
                ref(prim["indices"], "accessors", f"{where}.indices")
            if "material" in prim:
                ref(prim["material"], "materials", f"{where}.material")
    for i, material in enumerate(tables["materials"]):
        pbr = material.get("pbrMetallicRoughness", {})
        slots = (
            {**{f"pbrMetallicRoughness.{k}": v for k, v in pbr.items()}, **material}
            if isinstance(pbr, dict)
            else material
        )
        for name, slot in slots.items():
            if name.endswith("Texture") and isinstance(slot, dict):
                ref(slot.get("index"), "textures", f"materials[{i}].{name}.index")
    for i, texture in enumerate(tables["textures"]):
        if "source" in texture:
            ref(texture["source"], "images", f"textures[{i}].source")
        if "sampler" in texture:
            ref(texture["sampler"], "samplers", f"textures[{i}].sampler")
    for i, image in enumerate(tables["images"]):
        if "bufferView" in image:
            ref(image["bufferView"], "bufferViews", f"images[{i}].bufferView")
    for i, buffer in enumerate(tables["buffers"]):
        integer(buffer.get("byteLength"), f"buffers[{i}].byteLength", low=1)
    views = []
    for i, view in enumerate(tables["bufferViews"]):
        buffer = ref(view.get("buffer"), "buffers", f"bufferViews[{i}].buffer")
        start = integer(view.get("byteOffset", 0), f"bufferViews[{i}].byteOffset")
        length = integer(view.get("byteLength"), f"bufferViews[{i}].byteLength", low=1)
        stride = integer(view["byteStride"], f"bufferViews[{i}].byteStride", low=4) if "byteStride" in view else None
        if buffer == 0 and "uri" not in tables["buffers"][0] and start + length > len(binary):
            raise MeshError(
                f"{source}: glTF bufferViews[{i}] (bytes {start}..{start + length}) runs past the {len(binary)}-byte BIN chunk"
            )
        views.append((length, stride))
    for i, acc in enumerate(tables["accessors"]):
        where = f"accessors[{i}]"
        size = _COMPONENT_BYTES.get(acc.get("componentType"))
        width = _TYPE_WIDTH.get(acc.get("type"))
        if size is None or width is None:
            raise MeshError(f"{source}: glTF {where} has an unknown componentType or type")
        count = integer(acc.get("count"), f"{where}.count", low=1)
        if "bufferView" not in acc:
            continue  # all zeros (or sparse): no bytes to read
        length, stride = views[ref(acc["bufferView"], "bufferViews", f"{where}.bufferView")]
        offset = integer(acc.get("byteOffset", 0), f"{where}.byteOffset")
        need = offset + (count - 1) * (stride or size * width) + size * width
        if need > length:
            raise MeshError(f"{source}: glTF {where} needs {need} bytes of its buffer view, which has {length}")


def view_bytes(document: dict, binary: bytes, view: int) -> bytes:
    """The bytes of buffer view ``view``."""
    v = document["bufferViews"][view]
    start = v.get("byteOffset", 0)
    return binary[start : start + v["byteLength"]]


def accessor_array(document: dict, binary: bytes, index: int) -> np.ndarray:
    """An accessor's data as an array ``(count, components)`` (tightly packed
    views only, as :func:`glb_bytes` writes them)."""
    acc = document["accessors"][index]
    dtype = {_FLOAT: "<f4", _UINT16: "<u2", _UINT32: "<u4"}[acc["componentType"]]
    width = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}[acc["type"]]
    data = view_bytes(document, binary, acc["bufferView"])
    start = acc.get("byteOffset", 0)
    return np.frombuffer(data, dtype=dtype, count=acc["count"] * width, offset=start).reshape(acc["count"], width)


def check_tangents(tangents: np.ndarray, count: int, *, source: str = "tangents") -> np.ndarray:
    """(count, 4) float64 tangents as glTF requires them: xyz renormalised
    (they must be unit within 1e-3 already), w exactly +1 or -1. MeshError
    naming ``source`` otherwise."""
    t = np.asarray(tangents, dtype=np.float64)
    if t.ndim != 2 or t.shape[1] != 4:
        raise MeshError(f"{source}: tangents must be rows of 4 values (tx ty tz sign)")
    if len(t) != count:
        raise MeshError(f"{source}: {len(t)} tangents for {count} vertices (the tangents of another mesh?)")
    if not np.isfinite(t).all():
        raise MeshError(f"{source}: tangents are not all finite")
    length = np.linalg.norm(t[:, :3], axis=1)
    if len(t) and np.abs(length - 1.0).max() > 1e-3:
        raise MeshError(
            f"{source}: tangents are not unit vectors (length {float(length.min()):g} to {float(length.max()):g})"
        )
    if not np.isin(t[:, 3], (-1.0, 1.0)).all():
        raise MeshError(f"{source}: the bitangent sign (4th value) must be +1 or -1")
    out = t.copy()
    out[:, :3] /= length[:, None]
    return out


def object_to_tangent_map(mesh: Mesh, pixels: np.ndarray) -> tuple[Mesh, np.ndarray, np.ndarray]:
    """An object-space normal map of ``mesh`` re-expressed in the mesh's
    MikkTSpace basis, as ``bake --maps tangent`` encodes it (green up).

    ``mesh`` has UVs (normals are computed where it has none); ``pixels``
    (H, W, 3 or 4) float32, RGB = (N + 1) / 2 (:func:`toonbake.conventions.encode_normals`),
    A = coverage. Returns ``(mesh', tangents (V', 4) float64, map (H, W, 4)
    float32)``: ``mesh'`` is ``mesh`` with copies of the vertices whose
    corners got different tangents (:func:`toonbake.tangent.split_tangent_seams`;
    ``mesh`` itself when none did, always with normals), its per-vertex
    tangents for ``TANGENT``, and the tangent-space map: RGB = (n + 1) / 2
    at every texel whose centre sample (one per texel, as the bake's
    ``--samples 1``) lies on a triangle, in the basis interpolated there
    (:func:`toonbake.tangent.tangent_space_normals`); the map's other covered
    texels (its padding) take the nearest converted texel's value; flat
    (0.5, 0.5, 1) elsewhere. A is the input's (1 where it has none).
    """
    from toonbake import geometry
    from toonbake.conventions import decode_normals
    from toonbake.dilate import fill_nearest
    from toonbake.raster import rasterize
    from toonbake.tangent import corner_tangents, split_tangent_seams, tangent_frame, tangent_space_normals

    if mesh.uvs is None:
        raise MeshError(
            "the mesh has no texture coordinates (vt): convert on the low mesh the bake wrote (NAME.low.obj)"
        )
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] < 3:
        raise ImageError("the object-space normal map needs RGB or RGBA")
    height, width = pixels.shape[:2]
    if mesh.normals is None:
        mesh = mesh.replace(normals=geometry.vertex_normals(mesh.vertices, mesh.faces))
    corners = corner_tangents(mesh.vertices, mesh.faces, mesh.normals, mesh.uvs)
    split, tangents = split_tangent_seams(mesh, corners)
    frame = tangent_frame(split, corners)  # faces keep their order: corners stay valid
    raster = rasterize(mesh.uvs[mesh.faces], width, height, samples=1, border=geometry.boundary_edges(mesh.faces))
    n = decode_normals(pixels[..., :3].reshape(-1, 3)[raster.texel])
    ok = np.einsum("ij,ij->i", n, n) > 0  # texels that hold no normal stay unknown
    x = tangent_space_normals(frame, raster.triangle[ok], raster.bary[ok], n[ok]).astype(np.float64)
    texel = raster.texel[ok]
    sums = np.zeros((height * width, 3))
    for c in range(3):  # one sample per texel, but sum in case of several
        sums[:, c] = np.bincount(texel, weights=x[:, c], minlength=height * width)
    length = np.linalg.norm(sums, axis=1)
    known = (length > 0).reshape(height, width)
    values = np.zeros((height * width, 3))
    values[:] = (0.0, 0.0, 1.0)
    values[known.reshape(-1)] = sums[known.reshape(-1)] / length[known.reshape(-1), None]
    values = values.reshape(height, width, 3)
    alpha = pixels[..., 3] if pixels.shape[2] > 3 else np.ones((height, width), np.float32)
    values, _ = fill_nearest(values, known, where=alpha > 0)
    out = np.empty((height, width, 4), np.float32)
    out[..., :3] = values * 0.5 + 0.5
    out[..., 3] = alpha
    return split, tangents, out


def png_bytes(pixels: np.ndarray, *, dtype: str = "uint16", attributes: dict | None = None) -> bytes:
    """PNG file bytes of linear ``pixels`` (H, W, C) float32 in [0, 1] (the
    writer is :func:`toonbake.imageio.write_image`, through a temporary file)."""
    import tempfile

    from toonbake.imageio import write_image

    with tempfile.TemporaryDirectory(prefix="toonbake-") as d:
        path = os.path.join(d, "map.png")
        write_image(path, pixels, dtype=dtype, colorspace="linear", attributes=attributes or {})
        with open(path, "rb") as fh:
            return fh.read()
