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
    mesh file's own axes, exactly; ``up="z"`` adds a node rotation of -90
    degrees about x so a z-up mesh stands up in glTF's y-up world (the data,
    and so the object-space normal map, are unchanged).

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
"""

from __future__ import annotations

import json
import math
import os
import struct
from dataclasses import dataclass

import numpy as np

from toonbake.errors import ImageError, MeshError, OptionError
from toonbake.meshio import Mesh

ALPHA_MODES = ("OPAQUE", "MASK", "BLEND")
UP_AXES = ("y", "z")

_GLB_MAGIC = 0x46546C67  # "glTF"
_CHUNK_JSON = 0x4E4F534A  # "JSON"
_CHUNK_BIN = 0x004E4942  # "BIN\0"
_FLOAT, _UINT16, _UINT32 = 5126, 5123, 5125
_ARRAY_BUFFER, _ELEMENT_ARRAY_BUFFER = 34962, 34963
_LINEAR, _LINEAR_MIPMAP_LINEAR, _CLAMP_TO_EDGE = 9729, 9987, 33071
_TRIANGLES = 4
_MIME = {b"\x89PNG\r\n\x1a\n": "image/png", b"\xff\xd8\xff": "image/jpeg"}
#: Node rotation (x, y, z, w) taking z-up content to glTF's y-up: -90 deg about x.
_Z_UP_ROTATION = [-math.sqrt(0.5), 0.0, 0.0, math.sqrt(0.5)]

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


def glb_bytes(
    mesh: Mesh,
    texture: bytes,
    *,
    normal_map: bytes | None = None,
    name: str = "toonbake",
    alpha_mode: str = "OPAQUE",
    alpha_cutoff: float = 0.5,
    up: str = "y",
    double_sided: bool = False,
    generator: str = "toonbake",
) -> bytes:
    """The GLB file of ``mesh`` (with UVs; normals computed where it has
    none) textured with the image bytes ``texture``. See the module notes."""
    from toonbake.geometry import vertex_normals

    if mesh.uvs is None:
        raise MeshError("the mesh has no texture coordinates (vt): export the low mesh the bake wrote (NAME.low.obj)")
    alpha_mode = alpha_mode.upper()
    if alpha_mode not in ALPHA_MODES:
        raise OptionError("--alpha-mode", f"{alpha_mode!r} is not one of {', '.join(m.lower() for m in ALPHA_MODES)}")
    if not (math.isfinite(alpha_cutoff) and 0.0 <= alpha_cutoff <= 1.0):
        raise OptionError("--alpha-cutoff", f"must be in [0, 1], not {alpha_cutoff:g}")
    if up not in UP_AXES:
        raise OptionError("--up", f"{up!r} is not one of {', '.join(UP_AXES)}")
    texture_mime = image_mime(texture, source="--texture")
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
    index_accessor = accessor(indices, "SCALAR", index_type, _ELEMENT_ARRAY_BUFFER)
    images = [{"bufferView": buf.add(texture), "mimeType": texture_mime, "name": "toon atlas"}]
    textures = [{"sampler": 0, "source": 0, "name": "toon atlas"}]
    material = {
        "name": f"{name} toon",
        "pbrMetallicRoughness": {
            "baseColorFactor": [1.0, 1.0, 1.0, 1.0],
            "baseColorTexture": {"index": 0, "texCoord": 0},
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0,
        },
        "extensions": {"KHR_materials_unlit": {}},
        "alphaMode": alpha_mode,
        "doubleSided": bool(double_sided),
    }
    if alpha_mode == "MASK":
        material["alphaCutoff"] = float(alpha_cutoff)
    if normal_map is not None:
        images.append({"bufferView": buf.add(normal_map), "mimeType": normal_mime, "name": "object-space normal map"})
        textures.append({"sampler": 0, "source": 1, "name": "object-space normal map"})
        material["extras"] = {
            "toonbake": {
                "objectSpaceNormalTexture": {"index": 1, "texCoord": 0},
                "objectSpaceNormalEncoding": OBJECT_SPACE_NOTE,
            }
        }
    node = {"mesh": 0, "name": name}
    if up == "z":
        node["rotation"] = _Z_UP_ROTATION
    document = {
        "asset": {"version": "2.0", "generator": generator},
        "extensionsUsed": ["KHR_materials_unlit"],
        "scene": 0,
        "scenes": [{"nodes": [0], "name": name}],
        "nodes": [node],
        "meshes": [{"name": name, "primitives": [{"attributes": attributes, "indices": index_accessor, "material": 0, "mode": _TRIANGLES}]}],
        "materials": [material],
        "textures": textures,
        "images": images,
        "samplers": [{"magFilter": _LINEAR, "minFilter": _LINEAR_MIPMAP_LINEAR, "wrapS": _CLAMP_TO_EDGE, "wrapT": _CLAMP_TO_EDGE}],
        "accessors": accessors,
        "bufferViews": buf.views,
    }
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
        raise ImageError(f"{source}: has {channels} channel{'s' if channels > 1 else ''}; a normal map needs RGB or RGBA")
    return EmbeddedImage(data, mime, image.width, image.height, channels, image.bits)


def read_glb(data: bytes) -> tuple[dict, bytes]:
    """``(document, binary chunk)`` of GLB bytes; ValueError if malformed."""
    if len(data) < 20:
        raise ValueError("too short for a GLB file")
    magic, version, total = struct.unpack_from("<III", data, 0)
    if magic != _GLB_MAGIC or version != 2 or total != len(data):
        raise ValueError("not a glTF 2.0 binary")
    length, kind = struct.unpack_from("<II", data, 12)
    if kind != _CHUNK_JSON:
        raise ValueError("the first chunk is not JSON")
    document = json.loads(data[20 : 20 + length])
    binary = b""
    offset = 20 + length
    if offset < len(data):
        length, kind = struct.unpack_from("<II", data, offset)
        if kind != _CHUNK_BIN:
            raise ValueError("the second chunk is not BIN")
        binary = data[offset + 8 : offset + 8 + length]
    return document, binary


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
