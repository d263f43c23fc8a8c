"""The albedo map's colour: where a high mesh's colour comes from, and its
value at the bake's hits.

A mesh file gives its colour one of two ways (:class:`toonbake.meshio.Colour`):

* a base-colour texture, looked up at the hit's UV: an OBJ's ``map_Kd``
  (of its one material) or a glTF material's ``baseColorTexture`` (times
  its ``baseColorFactor``). Read through :mod:`toonbake.imageio`; PNG and
  JPEG textures are sRGB, EXR (and HDR) linear, an image tagged otherwise
  as its tag says. Bilinear, repeating past [0, 1] (both formats' default
  wrap), UV origin bottom-left, texel centres at half-integers
  (:mod:`toonbake.conventions`).
* vertex colours (PLY, OBJ ``v x y z r g b``, glTF ``COLOR_0``),
  interpolated at the hit with its barycentrics.

Everything here is linear: the map's values are averaged per texel in
linear light, and only the PNG is encoded to sRGB (:mod:`toonbake.maps`).
A texture wins over vertex colours in a file with both.
"""

from __future__ import annotations

import base64
import json
import os
import re

import numpy as np

from toonbake.errors import ImageError, MeshError
from toonbake.meshio import Colour, Mesh

#: Texture extensions whose values are linear when the file carries no tag.
LINEAR_TYPES = (".exr", ".hdr")


def vertex_colour(rgba: np.ndarray, *, linear: bool) -> Colour:
    """Colour from per-vertex RGBA (V, 3|4) in [0, 1]: display (sRGB) values,
    or linear ones with ``linear``."""
    rgba = np.asarray(rgba, dtype=np.float32)
    out = np.ones((len(rgba), 4), np.float32)
    out[:, : min(4, rgba.shape[1])] = rgba[:, :4]
    if not linear:
        from toonbake.imageio import srgb_to_linear

        out[:, :3] = srgb_to_linear(out[:, :3])
    return Colour(vertex=out, source="vertex colours")


def texture_rgba(pixels: np.ndarray, *, linear: bool) -> np.ndarray:
    """(H, W, 4) float32 linear straight-alpha RGBA from an image's pixels
    (H, W, C): grey (C = 1), grey and alpha (2), RGB (3) or RGBA (4+)."""
    from toonbake.imageio import srgb_to_linear

    pixels = np.asarray(pixels, dtype=np.float32)
    c = pixels.shape[2]
    out = np.ones(pixels.shape[:2] + (4,), np.float32)
    if c <= 2:
        out[..., :3] = pixels[..., :1]
        if c == 2:
            out[..., 3] = pixels[..., 1]
    else:
        out[..., : min(c, 4)] = pixels[..., :4]
    if not linear:
        out[..., :3] = srgb_to_linear(out[..., :3])
    return out


def _is_linear(image, name: str) -> bool:
    space = str(image.attributes.get("oiio:ColorSpace", "")).lower()
    if space:
        return "lin" in space
    return os.path.splitext(name)[1].lower() in LINEAR_TYPES


def texture_image(colour: Colour) -> np.ndarray:
    """(H, W, 4) float32 linear straight-alpha RGBA of ``colour``'s texture,
    read now; MeshError (the mesh file's problem) when it cannot be read."""
    from toonbake.imageio import read_image, read_image_bytes

    try:
        image = (
            read_image(colour.texture)
            if colour.texture_data is None
            else read_image_bytes(colour.texture_data, source=colour.texture)
        )
    except ImageError as exc:
        raise MeshError(f"{colour.origin}: base-colour texture {exc}") from None
    rgba = texture_rgba(image.pixels, linear=not colour.srgb and _is_linear(image, colour.texture))
    if colour.factor is not None:
        rgba *= np.asarray(colour.factor, np.float32).reshape(1, 1, 4)
    return rgba


def texture_colour(
    mesh_path: str, texture: str, data: bytes | None = None, *, factor=None, srgb: bool = False
) -> Colour:
    """Colour naming a texture file ``texture`` (or its bytes ``data``,
    named ``texture``) that the mesh file ``mesh_path`` names. ``srgb``:
    sRGB whatever the file's tag says (glTF's base colour is sRGB by the
    specification)."""
    return Colour(
        texture=texture,
        texture_data=data,
        factor=None if factor is None else tuple(float(f) for f in factor),
        srgb=srgb,
        source=os.path.basename(texture),
        origin=mesh_path,
    )


def _obj_lines(path: str, keys: tuple[str, ...]):
    """``(key, rest of line)`` of the lines of an OBJ or MTL file starting
    with one of ``keys``, in order. A regular expression over the bytes: an
    OBJ of millions of lines is scanned in C, not split into Python strings."""
    with open(path, "rb") as fh:
        data = fh.read()
    pattern = rb"^[ \t]*(" + b"|".join(re.escape(k.encode()) for k in keys) + rb")[ \t]+([^\r\n]*)"
    for match in re.finditer(pattern, data, re.M):
        # Latin-1 maps every byte (see toonbake.meshio): names may be anything.
        yield match.group(1).decode(), match.group(2).decode("latin-1").strip()


def obj_texture(path: str) -> Colour | None:
    """The colour of an OBJ's ``map_Kd`` texture, or None when its material
    has none. Only a single material: trimesh packs several materials'
    textures into one atlas and moves the UVs, which this texture would not
    follow."""
    with open(path, "rb") as fh:
        if b"mtllib" not in fh.read():
            return None  # no material library, no texture: spares a large file's line scan
    base = os.path.dirname(path)
    libraries, used = [], []
    for key, value in _obj_lines(path, ("mtllib", "usemtl")):
        if key == "mtllib":
            libraries.append(value)
        elif key == "usemtl" and value not in used:
            used.append(value)
    textures = {}  # material -> (texture path, MTL path)
    for library in libraries:
        mtl = os.path.join(base, library)
        if not os.path.isfile(mtl):
            continue  # trimesh goes on without it; so does the mesh, uncoloured
        material = None
        for key, value in _obj_lines(mtl, ("newmtl", "map_Kd")):
            if key == "newmtl":
                material = value
            elif key == "map_Kd" and material is not None:
                # Options (-s 1 1 1, -bm 1, ...) come first; the file name last.
                textures[material] = os.path.join(os.path.dirname(mtl), value.split()[-1])
    used = used or list(textures)
    textured = [m for m in used if m in textures]
    if not textured:
        return None
    if len(used) > 1:
        return Colour(
            problem=f"{path}: uses {len(used)} materials ({', '.join(used[:3])}{', ...' if len(used) > 3 else ''}); the albedo map takes one textured material"
        )
    return texture_colour(path, textures[textured[0]])


def _gltf_document(path: str) -> tuple[dict, bytes]:
    with open(path, "rb") as fh:
        data = fh.read()
    if path.lower().endswith(".glb"):
        from toonbake.gltf import read_glb

        return read_glb(data, source=path)
    document = json.loads(data.decode("utf-8"))
    buffers = document.get("buffers") or []
    binary = b""
    if buffers and "uri" in buffers[0]:
        binary = _uri_bytes(path, buffers[0]["uri"])
    return document, binary


def _uri_bytes(path: str, uri: str) -> bytes:
    if uri.startswith("data:"):
        return base64.b64decode(uri.split(",", 1)[1])
    from urllib.parse import unquote

    with open(os.path.join(os.path.dirname(path), unquote(uri)), "rb") as fh:
        return fh.read()


def gltf_texture(path: str) -> Colour | None:
    """The colour of a glTF's ``baseColorTexture`` (times ``baseColorFactor``),
    or None when its primitives' material has none. One material only, as
    for OBJ (:func:`obj_texture`); UV set 0 only (the one trimesh loads)."""
    document, binary = _gltf_document(path)
    materials = document.get("materials") or []
    used = sorted(
        {p["material"] for m in document.get("meshes") or [] for p in m.get("primitives") or [] if "material" in p}
    )
    pbr = {i: materials[i].get("pbrMetallicRoughness") or {} for i in used}
    textured = [i for i in used if "baseColorTexture" in pbr[i]]
    if not textured:
        return None
    if len(used) > 1:
        return Colour(problem=f"{path}: uses {len(used)} materials; the albedo map takes one textured material")
    info = pbr[textured[0]]["baseColorTexture"]
    if info.get("texCoord", 0) != 0:
        return Colour(
            problem=f"{path}: its baseColorTexture uses TEXCOORD_{info['texCoord']}; the albedo map reads TEXCOORD_0"
        )
    image = document["images"][document["textures"][info["index"]]["source"]]
    factor = pbr[textured[0]].get("baseColorFactor")
    if "bufferView" in image:
        from toonbake.gltf import view_bytes

        name = f"{os.path.basename(path)} image {document['textures'][info['index']]['source']}"
        return texture_colour(path, name, view_bytes(document, binary, image["bufferView"]), factor=factor, srgb=True)
    uri = image["uri"]
    if uri.startswith("data:"):
        return texture_colour(
            path, f"{os.path.basename(path)} (data URI)", _uri_bytes(path, uri), factor=factor, srgb=True
        )
    from urllib.parse import unquote

    return texture_colour(path, os.path.join(os.path.dirname(path), unquote(uri)), factor=factor, srgb=True)


def require_colour(mesh: Mesh, what: str) -> None:
    """MeshError naming ``what`` (the high mesh's file) when ``mesh`` has no
    usable colour for an albedo map."""
    colour = mesh.colour
    if colour is not None and colour.problem:
        raise MeshError(colour.problem)
    if colour is None or (colour.vertex is None and colour.texture is None):
        raise MeshError(
            f"{what}: has no colour for --maps albedo (no vertex colours, no base-colour texture: OBJ map_Kd, glTF baseColorTexture)"
        )
    if colour.texture_data is None and colour.texture is not None and not os.path.isfile(colour.texture):
        # Checked before the bake starts; a texture that exists but cannot
        # be decoded fails when the bake reads it (texture_image).
        raise MeshError(f"{colour.origin}: base-colour texture {colour.texture}: no such file")


def sample_bilinear(texture: np.ndarray, uv: np.ndarray) -> np.ndarray:
    """(N, C) float32 bilinear lookups of ``texture`` (H, W, C) at ``uv``
    (N, 2) float64 (v up, repeating)."""
    h, w = texture.shape[:2]
    x = uv[:, 0] * w - 0.5
    y = (1.0 - uv[:, 1]) * h - 0.5
    x0 = np.floor(x)
    y0 = np.floor(y)
    fx = (x - x0).astype(np.float32)[:, None]
    fy = (y - y0).astype(np.float32)[:, None]
    x0 = x0.astype(np.int64) % w
    y0 = y0.astype(np.int64) % h
    x1 = (x0 + 1) % w
    y1 = (y0 + 1) % h
    top = texture[y0, x0] * (1 - fx) + texture[y0, x1] * fx
    bottom = texture[y1, x0] * (1 - fx) + texture[y1, x1] * fx
    return (top * (1 - fy) + bottom * fy).astype(np.float32)


class ColourLookup:
    """A high mesh's colour at hits: ``at(prim, u, v)`` -> (N, 4) float32
    linear RGBA (Embree's barycentrics ``u``, ``v`` on triangles ``prim``)."""

    def __init__(self, mesh: Mesh, what: str = "the high mesh"):
        require_colour(mesh, what)
        colour = mesh.colour
        self.source = colour.source
        self.texture = None if colour.texture is None else texture_image(colour)
        if self.texture is not None:
            self.corners = mesh.uvs[mesh.faces]  # (F, 3, 2) float64: UVs to texel precision at any size
        else:
            self.corners = colour.vertex[mesh.faces]  # (F, 3, 4) float32

    def at(self, prim: np.ndarray, u: np.ndarray, v: np.ndarray) -> np.ndarray:
        c = self.corners[prim]
        u = np.asarray(u, dtype=c.dtype)[:, None]
        v = np.asarray(v, dtype=c.dtype)[:, None]
        value = c[:, 0] + u * (c[:, 1] - c[:, 0]) + v * (c[:, 2] - c[:, 0])
        if self.texture is None:
            return value.astype(np.float32)
        return sample_bilinear(self.texture, value)
