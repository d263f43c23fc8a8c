"""Valid seed files and deterministic mutators for the parser fuzz tests.

Every case is ``(kind, mutation, index)``: the seed file of ``kind`` (a few
hundred bytes of a small relief mesh or a 16 x 16 normal map) changed by
``mutation`` with ``numpy.random.default_rng([kind_id, mutation_id, index])``,
so a failing case is reproduced from its test id alone.
"""

from __future__ import annotations

import json
import re
import struct
import zlib

import numpy as np

#: Replacement numbers: huge, negative, NaN, infinite, denormal, off-by-one
#: at the integer widths the parsers use.
NASTY_NUMBERS = [
    "1e308",
    "-1e308",
    "1e400",
    "-1e400",
    "nan",
    "NaN",
    "-nan",
    "inf",
    "-inf",
    "-1",
    "0",
    "-0",
    "2147483647",
    "-2147483648",
    "4294967295",
    "4294967296",
    "99999999999999999999",
    "1e-320",
    "3.4e38",
    "1.5",
]
NASTY_INTS = [
    "0",
    "-1",
    "-999999",
    "1",
    "2",
    "7",
    "65535",
    "2147483647",
    "4294967295",
    "99999999999",
    "-2147483648",
    "1e3",
    "x",
]


# --- seed files -----------------------------------------------------------


def seed_mesh():
    """A 4 x 4-cell relief (32 faces) over the unit quad with normals and UVs."""
    from toonbake import procedural

    return procedural.heightfield(
        lambda x, y: 0.02 * np.sin(3 * x) * np.cos(2 * y),
        lambda x, y: (0.06 * np.cos(3 * x) * np.cos(2 * y), -0.04 * np.sin(3 * x) * np.sin(2 * y)),
        4,
    )


def obj_bytes(mesh) -> bytes:
    import os
    import tempfile

    from toonbake.meshio import write_obj

    fd, path = tempfile.mkstemp(suffix=".obj")
    os.close(fd)
    try:
        write_obj(path, mesh)
        with open(path, "rb") as fh:
            return fh.read()
    finally:
        os.unlink(path)


def _ply_header(mesh, fmt: str) -> str:
    return (
        f"ply\nformat {fmt} 1.0\nelement vertex {len(mesh.vertices)}\n"
        "property float x\nproperty float y\nproperty float z\n"
        "property float nx\nproperty float ny\nproperty float nz\n"
        f"element face {len(mesh.faces)}\nproperty list uchar int vertex_indices\nend_header\n"
    )


def ply_ascii_bytes(mesh) -> bytes:
    rows = [" ".join(f"{x:.6g}" for x in row) for row in np.hstack([mesh.vertices, mesh.normals])]
    faces = [f"3 {a} {b} {c}" for a, b, c in mesh.faces]
    return (_ply_header(mesh, "ascii") + "\n".join(rows + faces) + "\n").encode()


def ply_binary_bytes(mesh) -> bytes:
    verts = np.hstack([mesh.vertices, mesh.normals]).astype("<f4").tobytes()
    face = np.dtype([("n", "u1"), ("i", "<i4", 3)])
    faces = np.zeros(len(mesh.faces), face)
    faces["n"], faces["i"] = 3, mesh.faces
    return _ply_header(mesh, "binary_little_endian").encode() + verts + faces.tobytes()


def _facet_normals(mesh) -> np.ndarray:
    c = mesh.vertices[mesh.faces]
    n = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def stl_ascii_bytes(mesh) -> bytes:
    lines = ["solid relief"]
    for n, tri in zip(_facet_normals(mesh), mesh.vertices[mesh.faces]):
        lines.append("facet normal " + " ".join(f"{x:.6g}" for x in n))
        lines.append("outer loop")
        lines += ["vertex " + " ".join(f"{x:.6g}" for x in p) for p in tri]
        lines += ["endloop", "endfacet"]
    lines.append("endsolid relief")
    return ("\n".join(lines) + "\n").encode()


def stl_binary_bytes(mesh) -> bytes:
    rec = np.dtype([("n", "<f4", 3), ("v", "<f4", (3, 3)), ("attr", "<u2")])
    body = np.zeros(len(mesh.faces), rec)
    body["n"], body["v"] = _facet_normals(mesh), mesh.vertices[mesh.faces]
    return b"toonbake fuzz seed".ljust(80, b" ") + struct.pack("<I", len(mesh.faces)) + body.tobytes()


def png_texture_bytes() -> bytes:
    from toonbake.gltf import png_bytes

    return png_bytes(np.full((2, 2, 4), 0.5, np.float32), dtype="uint8")


def glb_seed_bytes(mesh) -> bytes:
    from toonbake.gltf import glb_bytes

    return glb_bytes(mesh, png_texture_bytes())


def normal_map(size: int = 16) -> np.ndarray:
    """(size, size, 4) float32: an encoded bump, alpha 1 inside a disc."""
    t = (np.arange(size) + 0.5) / size * 2 - 1
    x, y = np.meshgrid(t, -t)
    n = np.stack([0.3 * x, 0.3 * y, np.ones_like(x)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    alpha = (x * x + y * y < 0.9).astype(np.float32)[..., None]
    return np.concatenate([(n + 1) / 2, alpha], -1).astype(np.float32)


def image_bytes(ext: str, dtype: str) -> bytes:
    import os
    import tempfile

    from toonbake.imageio import write_image

    fd, path = tempfile.mkstemp(suffix=ext)
    os.close(fd)
    try:
        write_image(path, normal_map(), dtype=dtype)
        with open(path, "rb") as fh:
            return fh.read()
    finally:
        os.unlink(path)


def _written(writer, suffix: str, mesh) -> bytes:
    import os
    import tempfile

    fd, path = tempfile.mkstemp(suffix=suffix)
    os.close(fd)
    try:
        writer(path, mesh)
        with open(path, "rb") as fh:
            return fh.read()
    finally:
        os.unlink(path)


def fbx_bytes(mesh) -> bytes:
    """ASCII FBX 7.4 (tests/mesh_files.py), under a translated, rotated node."""
    from mesh_files import write_fbx

    return _written(lambda p, m: write_fbx(p, m, translation=(0, 0, 0.05), rotation=(0, 0, 90)), ".fbx", mesh)


def dae_bytes(mesh) -> bytes:
    from mesh_files import write_dae

    return _written(write_dae, ".dae", mesh)


def seeds() -> dict[str, bytes]:
    """The valid file of each kind, by kind (the kind's extension follows its first dot-less word)."""
    mesh = seed_mesh()
    return {
        "obj": obj_bytes(mesh),
        "ply_ascii": ply_ascii_bytes(mesh),
        "ply_binary": ply_binary_bytes(mesh),
        "stl_ascii": stl_ascii_bytes(mesh),
        "stl_binary": stl_binary_bytes(mesh),
        "glb": glb_seed_bytes(mesh),
        "png16": image_bytes(".png", "uint16"),
        "png8": image_bytes(".png", "uint8"),
        "exr": image_bytes(".exr", "half"),
        "fbx": fbx_bytes(mesh),
        "dae": dae_bytes(mesh),
    }


EXTENSIONS = {
    "obj": ".obj",
    "ply_ascii": ".ply",
    "ply_binary": ".ply",
    "stl_ascii": ".stl",
    "stl_binary": ".stl",
    "glb": ".glb",
    "png16": ".png",
    "png8": ".png",
    "exr": ".exr",
    # Last, so the random streams of the kinds before them stay as they were.
    "fbx": ".fbx",
    "dae": ".dae",
}


# --- generic mutators -----------------------------------------------------


def flip_bytes(data: bytes, rng, *, start: int = 0) -> bytes:
    """1..8 random bytes (at or after ``start``) XORed with random non-zero values."""
    b = bytearray(data)
    for pos in rng.integers(start, len(b), size=int(rng.integers(1, 9))):
        b[pos] ^= int(rng.integers(1, 256))
    return bytes(b)


def truncate(data: bytes, rng) -> bytes:
    return data[: int(rng.integers(0, len(data)))]


def _lines(data: bytes) -> list[bytes]:
    return data.split(b"\n")


def duplicate_lines(data: bytes, rng) -> bytes:
    lines = _lines(data)
    for _ in range(int(rng.integers(1, 4))):
        i = int(rng.integers(0, len(lines)))
        lines.insert(int(rng.integers(0, len(lines) + 1)), lines[i])
    return b"\n".join(lines)


def remove_lines(data: bytes, rng) -> bytes:
    lines = _lines(data)
    for _ in range(int(rng.integers(1, 4))):
        if len(lines) > 1:
            del lines[int(rng.integers(0, len(lines)))]
    return b"\n".join(lines)


_NUMBER = re.compile(rb"-?\d+(?:\.\d*)?(?:e[-+]?\d+)?", re.IGNORECASE)


def nasty_numbers(data: bytes, rng, *, where: re.Pattern | None = None, choices=NASTY_NUMBERS) -> bytes:
    """1..3 numbers (on lines matching ``where``) replaced by NASTY_NUMBERS."""
    lines = _lines(data)
    candidates = [i for i, line in enumerate(lines) if _NUMBER.search(line) and (where is None or where.match(line))]
    for _ in range(int(rng.integers(1, 4))):
        i = candidates[int(rng.integers(0, len(candidates)))]
        spans = [m.span() for m in _NUMBER.finditer(lines[i])]
        a, b = spans[int(rng.integers(0, len(spans)))]
        lines[i] = lines[i][:a] + choices[int(rng.integers(0, len(choices)))].encode() + lines[i][b:]
    return b"\n".join(lines)


def nasty_floats(data: bytes, rng, *, start: int, stop: int) -> bytes:
    """1..4 aligned float32 slots in data[start:stop] set to NaN, inf, huge or negative."""
    b = bytearray(data)
    values = [np.nan, np.inf, -np.inf, 3.4e38, -3.4e38, -1.0, 0.0, 1e-45]
    for _ in range(int(rng.integers(1, 5))):
        pos = start + 4 * int(rng.integers(0, (stop - start) // 4))
        b[pos : pos + 4] = struct.pack("<f", values[int(rng.integers(0, len(values)))])
    return bytes(b)


def nasty_uint32(rng) -> int:
    return int(
        rng.choice([0, 1, 2, 3, 31, 32, 33, 1000, 65535, 2**31 - 1, 2**31, 2**32 - 1, int(rng.integers(0, 2**32))])
    )


# --- format-aware mutators ------------------------------------------------


def obj_bad_indices(data: bytes, rng) -> bytes:
    return nasty_numbers(data, rng, where=re.compile(rb"f "), choices=NASTY_INTS)


def ply_wrong_counts(data: bytes, rng) -> bytes:
    """An ``element vertex|face N`` count changed (the body is left alone)."""

    def swap(m):
        return m.group(1) + NASTY_INTS[int(rng.integers(0, len(NASTY_INTS)))].encode()

    which = [rb"(element vertex )\d+", rb"(element face )\d+"][int(rng.integers(0, 2))]
    return re.sub(which, swap, data, count=1)


def ply_header_end(data: bytes) -> int:
    return data.index(b"end_header\n") + len(b"end_header\n")


def ply_binary_body_floats(data: bytes, rng) -> bytes:
    start = ply_header_end(data)
    vertex_count = int(re.search(rb"element vertex (\d+)", data).group(1))
    return nasty_floats(data, rng, start=start, stop=start + 24 * vertex_count)


def ply_binary_bad_indices(data: bytes, rng) -> bytes:
    start = ply_header_end(data) + 24 * int(re.search(rb"element vertex (\d+)", data).group(1))
    b = bytearray(data)
    faces = (len(b) - start) // 13
    for _ in range(int(rng.integers(1, 4))):
        f = int(rng.integers(0, faces))
        if rng.random() < 0.3:  # the list length byte
            b[start + 13 * f] = int(rng.choice([0, 1, 2, 4, 255]))
        else:
            pos = start + 13 * f + 1 + 4 * int(rng.integers(0, 3))
            b[pos : pos + 4] = struct.pack("<i", int(rng.choice([-1, -(2**31), 2**31 - 1, 25, 26, 10**6])))
    return bytes(b)


def stl_binary_wrong_count(data: bytes, rng) -> bytes:
    return data[:80] + struct.pack("<I", nasty_uint32(rng)) + data[84:]


def stl_binary_floats(data: bytes, rng) -> bytes:
    # Only the vertex slots of the 50-byte records (12 normal, 36 vertex, 2 attribute bytes).
    b = bytearray(data)
    count = struct.unpack_from("<I", data, 80)[0]
    values = [np.nan, np.inf, -np.inf, 3.4e38, -3.4e38, 0.0]
    for _ in range(int(rng.integers(1, 5))):
        pos = 84 + 50 * int(rng.integers(0, count)) + 12 + 4 * int(rng.integers(0, 9))
        b[pos : pos + 4] = struct.pack("<f", values[int(rng.integers(0, len(values)))])
    return bytes(b)


def _glb_split(data: bytes) -> tuple[dict, bytes]:
    json_len = struct.unpack_from("<I", data, 12)[0]
    doc = json.loads(data[20 : 20 + json_len])
    bin_len = struct.unpack_from("<I", data, 20 + json_len)[0]
    binary = data[28 + json_len : 28 + json_len + bin_len]
    return doc, binary


def glb_pack(doc: dict | bytes, binary: bytes) -> bytes:
    """A GLB with correct lengths around ``doc`` (a dict or raw JSON bytes)."""
    text = doc if isinstance(doc, bytes) else json.dumps(doc, separators=(",", ":")).encode()
    text += b" " * (-len(text) % 4)
    binary += b"\0" * (-len(binary) % 4)
    body = struct.pack("<II", len(text), 0x4E4F534A) + text + struct.pack("<II", len(binary), 0x004E4942) + binary
    return struct.pack("<III", 0x46546C67, 2, 12 + len(body)) + body


def glb_chunk_lengths(data: bytes, rng) -> bytes:
    """The total, JSON or BIN chunk length set to a random value."""
    json_len = struct.unpack_from("<I", data, 12)[0]
    offset = [8, 12, 20 + json_len][int(rng.integers(0, 3))]
    return data[:offset] + struct.pack("<I", nasty_uint32(rng)) + data[offset + 4 :]


def glb_chunk_types(data: bytes, rng) -> bytes:
    json_len = struct.unpack_from("<I", data, 12)[0]
    offset = [0, 4, 16, 24 + json_len][int(rng.integers(0, 4))]
    return data[:offset] + struct.pack("<I", nasty_uint32(rng)) + data[offset + 4 :]


def _json_paths(node, path=()):
    """Paths to every int/float leaf of a JSON document."""
    if isinstance(node, dict):
        for k, v in node.items():
            yield from _json_paths(v, path + (k,))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from _json_paths(v, path + (i,))
    elif isinstance(node, (int, float)) and not isinstance(node, bool):
        yield path


def glb_json_numbers(data: bytes, rng) -> bytes:
    """1..3 numbers of the glTF JSON (counts, offsets, lengths, indices,
    component types, bounds) changed; the container stays well-formed."""
    doc, binary = _glb_split(data)
    paths = list(_json_paths(doc))
    values = [-1, 0, 1, 2, 3, 5120, 5123, 5125, 5126, 65535, 2**31, 2**53, 1e308, float("nan"), 0.5, "x", None]
    for _ in range(int(rng.integers(1, 4))):
        path = paths[int(rng.integers(0, len(paths)))]
        node = doc
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = values[int(rng.integers(0, len(values)))]
    return glb_pack(json.dumps(doc).replace("NaN", "nan").encode() if rng.random() < 0.2 else doc, binary)


def glb_json_structure(data: bytes, rng) -> bytes:
    """A top-level array emptied or removed, an attribute dropped, or the JSON text cut or flipped."""
    doc, binary = _glb_split(data)
    choice = int(rng.integers(0, 5))
    keys = ["accessors", "bufferViews", "buffers", "meshes", "nodes", "scenes", "images", "textures", "materials"]
    key = keys[int(rng.integers(0, len(keys)))]
    if choice == 0:
        doc.pop(key, None)
    elif choice == 1:
        doc[key] = []
    elif choice == 2:
        attrs = doc["meshes"][0]["primitives"][0]["attributes"]
        attrs.pop(sorted(attrs)[int(rng.integers(0, len(attrs)))])
    elif choice == 3:
        text = json.dumps(doc).encode()
        return glb_pack(text[: int(rng.integers(0, len(text)))], binary)
    else:
        return glb_pack(flip_bytes(json.dumps(doc).encode(), rng), binary)
    return glb_pack(doc, binary)


def glb_binary(data: bytes, rng) -> bytes:
    """The BIN chunk flipped (float/index bytes) or cut short (lengths fixed up)."""
    doc, binary = _glb_split(data)
    if rng.random() < 0.5:
        return glb_pack(doc, binary[: int(rng.integers(0, len(binary)))])
    return glb_pack(doc, flip_bytes(binary, rng))


def _png_chunks(data: bytes) -> list[tuple[int, bytes, bytes]]:
    """(offset, type, payload) of each chunk."""
    chunks, pos = [], 8
    while pos + 8 <= len(data):
        length, kind = struct.unpack_from(">I4s", data, pos)
        chunks.append((pos, kind, data[pos + 8 : pos + 8 + length]))
        pos += 12 + length
    return chunks


def _png_chunk(kind: bytes, payload: bytes) -> bytes:
    return struct.pack(">I", len(payload)) + kind + payload + struct.pack(">I", zlib.crc32(kind + payload))


def png_header_fields(data: bytes, rng) -> bytes:
    """An IHDR field (width, height, depth, colour type, interlace, ...) changed, CRC recomputed."""
    pos, kind, ihdr = _png_chunks(data)[0]
    w, h, depth, colour, comp, filt, interlace = struct.unpack(">IIBBBBB", ihdr)
    field = int(rng.integers(0, 7))
    fields = [w, h, depth, colour, comp, filt, interlace]
    fields[field] = nasty_uint32(rng) if field < 2 else int(rng.choice([0, 1, 2, 3, 4, 6, 7, 8, 16, 255]))
    new = struct.pack(">IIBBBBB", *fields)
    return data[:pos] + _png_chunk(b"IHDR", new) + data[pos + 12 + len(ihdr) :]


def png_chunk_lengths(data: bytes, rng) -> bytes:
    chunks = _png_chunks(data)
    pos = chunks[int(rng.integers(0, len(chunks)))][0]
    return data[:pos] + struct.pack(">I", nasty_uint32(rng)) + data[pos + 4 :]


def png_pixel_data(data: bytes, rng) -> bytes:
    """The deflate stream flipped or cut with valid CRCs (so decoding, not the CRC check, meets it)."""
    out = data[:8]
    for _, kind, payload in _png_chunks(data):
        if kind == b"IDAT":
            payload = flip_bytes(payload, rng) if rng.random() < 0.6 else truncate(payload, rng)
        out += _png_chunk(kind, payload)
    return out


def exr_header_end(data: bytes) -> int:
    """Offset just after the header's terminating zero byte."""
    pos = 8
    while data[pos] != 0:
        name_end = data.index(b"\0", pos)
        type_end = data.index(b"\0", name_end + 1)
        size = struct.unpack_from("<i", data, type_end + 1)[0]
        pos = type_end + 5 + size
    return pos + 1


def exr_attribute(data: bytes, name: bytes) -> tuple[int, int]:
    """(offset, size) of attribute ``name``'s value."""
    pos = 8
    while data[pos] != 0:
        name_end = data.index(b"\0", pos)
        type_end = data.index(b"\0", name_end + 1)
        size = struct.unpack_from("<i", data, type_end + 1)[0]
        if data[pos:name_end] == name:
            return type_end + 5, size
        pos = type_end + 5 + size
    raise KeyError(name)


def exr_windows(data: bytes, rng) -> bytes:
    """dataWindow or displayWindow coordinates set to huge, negative or inverted values."""
    name = [b"dataWindow", b"displayWindow"][int(rng.integers(0, 2))]
    pos, _ = exr_attribute(data, name)
    b = bytearray(data)
    for _ in range(int(rng.integers(1, 3))):
        slot = pos + 4 * int(rng.integers(0, 4))
        b[slot : slot + 4] = struct.pack(
            "<i", int(rng.choice([-(2**31), -70000, -1, 0, 1, 15, 16, 17, 70000, 2**31 - 1]))
        )
    return bytes(b)


def exr_header_bytes(data: bytes, rng) -> bytes:
    """Random bytes of the header (attribute names, types, sizes, channel list) flipped."""
    end = exr_header_end(data)
    return flip_bytes(data[:end], rng, start=4) + data[end:]


def exr_offsets(data: bytes, rng) -> bytes:
    """A line-offset table entry or a chunk's size field set to a random value."""
    end = exr_header_end(data)
    b = bytearray(data)
    pos = end + 8 * int(rng.integers(0, 2)) if rng.random() < 0.6 else int(rng.integers(end, len(b) - 8))
    b[pos : pos + 8] = struct.pack("<Q", int(rng.choice([0, 1, 2**31, 2**63 - 1, len(data), len(data) + 100])))
    return bytes(b)


_FBX_COUNT = re.compile(rb"\*(\d+)")
_FBX_ARRAY = re.compile(rb"(\s*a: )(.*)")


def fbx_array_counts(data: bytes, rng) -> bytes:
    """1..2 array counts (``Vertices: *75``) changed; the arrays are left alone."""
    spans = [m.span(1) for m in _FBX_COUNT.finditer(data)]
    b = data
    for _ in range(int(rng.integers(1, 3))):
        a, e = spans[int(rng.integers(0, len(spans)))]
        b = b[:a] + NASTY_INTS[int(rng.integers(0, len(NASTY_INTS)))].encode() + b[e:]
    return b


def fbx_array_lengths(data: bytes, rng) -> bytes:
    """An ``a:`` array cut, emptied, lengthened or given a stray comma; its count is left as declared."""
    lines = _lines(data)
    arrays = [i for i, line in enumerate(lines) if _FBX_ARRAY.match(line)]
    i = arrays[int(rng.integers(0, len(arrays)))]
    head, body = _FBX_ARRAY.match(lines[i]).groups()
    items = body.split(b",")
    choice = int(rng.integers(0, 5))
    if choice == 0:
        items = items[: int(rng.integers(0, len(items)))]
    elif choice == 1:
        items = []
    elif choice == 2:
        items += items[: int(rng.integers(1, len(items) + 1))]
    elif choice == 3:
        items.insert(int(rng.integers(0, len(items) + 1)), b"")
    else:
        del items[int(rng.integers(0, len(items)))]
    lines[i] = head + b",".join(items)
    return b"\n".join(lines)


def fbx_properties(data: bytes, rng) -> bytes:
    """A ``P:`` property's or a mapping's value changed: too few values,
    a string for a number, an unknown mapping or reference type."""
    lines = _lines(data)
    props = [
        i
        for i, line in enumerate(lines)
        if line.lstrip().startswith((b"P: ", b"MappingInformationType", b"ReferenceInformationType", b"C: "))
    ]
    i = props[int(rng.integers(0, len(props)))]
    line = lines[i]
    choice = int(rng.integers(0, 4))
    if choice == 0:
        lines[i] = line[: line.rindex(b",")] if b"," in line else line + b","  # one value fewer
    elif choice == 1:
        lines[i] = line + b',"x"'
    elif choice == 2:
        lines[i] = re.sub(rb'"[A-Za-z ]+"', b'"Bogus"', line, count=1 + int(rng.integers(0, 2)))
    else:
        lines[i] = line.split(b":")[0] + b":"
    return b"\n".join(lines)


def fbx_structure(data: bytes, rng) -> bytes:
    """A brace removed or added, or a node renamed."""
    b = bytearray(data)
    choice = int(rng.integers(0, 3))
    if choice == 0:
        braces = [m.start() for m in re.finditer(rb"[{}]", data)]
        del b[braces[int(rng.integers(0, len(braces)))]]
        return bytes(b)
    if choice == 1:
        pos = int(rng.integers(0, len(b)))
        return bytes(b[:pos] + b"{}"[int(rng.integers(0, 2)) :][:1] + b[pos:])
    names = [m.span(1) for m in re.finditer(rb"^\s*(\w+):", data, re.MULTILINE)]
    a, e = names[int(rng.integers(0, len(names)))]
    return bytes(b[:a] + b"Xyz" + b[e:])


_DAE_ATTR = re.compile(rb'((?:count|stride|offset|set)=")(\d+)(")')


def dae_counts(data: bytes, rng) -> bytes:
    """1..3 count, stride, offset or set attributes (accessors, float_arrays,
    triangles, inputs) changed; the data is left alone."""
    b = data
    for _ in range(int(rng.integers(1, 4))):
        spans = [m.span(2) for m in _DAE_ATTR.finditer(b)]  # the last edit moved them
        a, e = spans[int(rng.integers(0, len(spans)))]
        b = b[:a] + NASTY_INTS[int(rng.integers(0, len(NASTY_INTS)))].encode() + b[e:]
    return b


def dae_arrays(data: bytes, rng) -> bytes:
    """A <float_array> or <p> list cut, emptied or lengthened (counts left as declared)."""
    spans = [m.span(2) for m in re.finditer(rb"(<float_array[^>]*>|<p>)([^<]*)<", data)]
    a, e = spans[int(rng.integers(0, len(spans)))]
    items = data[a:e].split()
    choice = int(rng.integers(0, 3))
    if choice == 0:
        items = items[: int(rng.integers(0, len(items)))]
    elif choice == 1:
        items = []
    else:
        items += items[: int(rng.integers(1, len(items) + 1))]
    return data[:a] + b" ".join(items) + data[e:]


def dae_xml(data: bytes, rng) -> bytes:
    """Broken XML: a tag removed or cut, an attribute's quote dropped, a
    reference (``#pa``, ``url``) pointed nowhere, or a tag renamed."""
    tags = [m.span() for m in re.finditer(rb"<[^>]*>", data)]
    a, e = tags[int(rng.integers(0, len(tags)))]
    choice = int(rng.integers(0, 5))
    if choice == 0:
        return data[:a] + data[e:]
    if choice == 1:
        return data[: a + int(rng.integers(1, e - a))] + data[e:]
    if choice == 2:
        quotes = [m.start() for m in re.finditer(rb'"', data)]
        q = quotes[int(rng.integers(0, len(quotes)))]
        return data[:q] + data[q + 1 :]
    if choice == 3:
        refs = [m.span(1) for m in re.finditer(rb'(?:source|url)="#(\w+)"', data)]
        r0, r1 = refs[int(rng.integers(0, len(refs)))]
        return data[:r0] + b"nowhere" + data[r1:]
    name = re.match(rb"</?(\w+)", data[a:e])
    if name is None:
        return data[:a] + data[e:]
    return data[: a + name.end(1) - 2] + b"Xq" + data[a + name.end(1) :]


def text_mutations(numbers_where=None):
    return {
        "flip": lambda d, r: flip_bytes(d, r),
        "truncate": truncate,
        "duplicate_lines": duplicate_lines,
        "remove_lines": remove_lines,
        "numbers": lambda d, r: nasty_numbers(d, r, where=numbers_where),
    }


#: Mutators by kind, by name.
MUTATIONS = {
    "obj": {**text_mutations(), "bad_indices": obj_bad_indices},
    "ply_ascii": {**text_mutations(), "wrong_counts": ply_wrong_counts},
    "ply_binary": {
        "flip": lambda d, r: flip_bytes(d, r),
        "flip_header": lambda d, r: flip_bytes(d[: ply_header_end(d)], r) + d[ply_header_end(d) :],
        "truncate": truncate,
        "wrong_counts": ply_wrong_counts,
        "floats": ply_binary_body_floats,
        "bad_indices": ply_binary_bad_indices,
    },
    "stl_ascii": {**text_mutations(re.compile(rb"\s*vertex"))},
    "stl_binary": {
        "flip": lambda d, r: flip_bytes(d, r),
        "truncate": truncate,
        "wrong_count": stl_binary_wrong_count,
        "floats": stl_binary_floats,
    },
    "glb": {
        "flip": lambda d, r: flip_bytes(d, r),
        "truncate": truncate,
        "chunk_lengths": glb_chunk_lengths,
        "chunk_types": glb_chunk_types,
        "json_numbers": glb_json_numbers,
        "json_structure": glb_json_structure,
        "binary": glb_binary,
    },
    "png16": {
        "flip": lambda d, r: flip_bytes(d, r, start=8),
        "truncate": truncate,
        "header": png_header_fields,
        "chunk_lengths": png_chunk_lengths,
        "pixels": png_pixel_data,
    },
    "exr": {
        "flip": lambda d, r: flip_bytes(d, r, start=4),
        "truncate": truncate,
        "windows": exr_windows,
        "header": exr_header_bytes,
        "offsets": exr_offsets,
    },
    "fbx": {
        **text_mutations(re.compile(rb"\s*a: ")),
        "array_counts": fbx_array_counts,
        "array_lengths": fbx_array_lengths,
        "properties": fbx_properties,
        "structure": fbx_structure,
    },
    "dae": {
        **text_mutations(re.compile(rb"\s*<(?:source|visual_scene)|\s*<p>")),
        "counts": dae_counts,
        "arrays": dae_arrays,
        "xml": dae_xml,
    },
}
MUTATIONS["png8"] = MUTATIONS["png16"]

KINDS = list(EXTENSIONS)


def mutate(seed: bytes, kind: str, mutation: str, index: int) -> bytes:
    """Case ``index`` of ``mutation`` on the seed file of ``kind``: the same bytes on every run."""
    rng = np.random.default_rng([KINDS.index(kind), sorted(MUTATIONS[kind]).index(mutation), index])
    return MUTATIONS[kind][mutation](seed, rng)
