"""OpenEXR files, scanline ZIP, deflated by ISA-L (:mod:`toonbake.deflate`)
on every core.

Why not OpenImageIO's EXR writer (OpenEXR): it deflates a 2048^2 float
RGBA normal map in 0.58 s on this project's machine, the largest single
cost of writing a bake, and it ignores the zip level it is given. The
same blocks deflated by ISA-L at level 2 on two threads take 0.16 s
against its 0.50 s (a quiet run of bench/bench_io.py), for a file 1%
larger. What is written here is only the
container (OpenEXR file layout, version 2, single-part scanline): the
magic and version, the header attributes OpenImageIO writes for
toonbake's images (the required ones, ``colorInteropID`` for the colour
space, and string attributes), the offset table, and one chunk per 16
scanlines. Each chunk holds its lines channel by channel (channels in
name order), little-endian, prepared as OpenEXR's ZIP codec prepares them
(the even bytes, then the odd ones, each minus the byte before plus 128)
and deflated as one zlib stream, or raw where that is no smaller (as
OpenEXR does). Reading stays with OpenImageIO (OpenEXR), which the tests
check these files against.
"""

from __future__ import annotations

import os
import struct
from collections import deque
from concurrent.futures import ThreadPoolExecutor

import numpy as np

from toonbake import deflate

#: ISA-L deflate levels accepted (0 fastest, 3 smallest).
LEVELS = deflate.LEVELS
#: Scanlines per chunk: fixed by the ZIP codec.
LINES = 16
#: OpenEXR pixel types by name, and their sizes in bytes.
PIXEL_TYPES = {"half": (1, 2), "float": (2, 4)}
_MAGIC = 20000630
_VERSION = 2
_ZIP_COMPRESSION = 3
#: Default threads at most (each holds two chunks in flight).
_THREADS = 8
#: Longest attribute name without the "long names" flag (OpenEXR 2).
_NAME_BYTES = 31


def _attribute(name: str, kind: str, value: bytes) -> bytes:
    return name.encode() + b"\0" + kind.encode() + b"\0" + struct.pack("<i", len(value)) + value


def check(names, pixel_type: str, attributes: dict, level) -> None:
    """ValueError unless this writer can store channels ``names`` of
    ``pixel_type`` with string ``attributes`` at ``level``: names of 1 to
    31 bytes without NUL (an attribute's, 31 without OpenEXR's long-name
    flag, which this writer does not set), values str."""
    if level not in LEVELS:
        raise ValueError(f"EXR deflate level must be one of {', '.join(map(str, LEVELS))}, not {level!r}")
    if pixel_type not in PIXEL_TYPES:
        raise ValueError(f"EXR pixel type must be one of {', '.join(PIXEL_TYPES)}, not {pixel_type!r}")
    if not names or len(set(names)) != len(names):
        raise ValueError(f"EXR channel names must be distinct, not {list(names)}")
    for key in list(names) + list(attributes):
        raw = str(key).encode("utf-8")
        if not 1 <= len(raw) <= _NAME_BYTES or b"\0" in raw:
            raise ValueError(f"EXR name {key!r} must be 1-{_NAME_BYTES} bytes without NUL")
    for key, value in attributes.items():
        if not isinstance(value, str):
            raise ValueError(f"EXR attribute {key!r} must be a string, not {type(value).__name__}")


def channel_order(names) -> np.ndarray:
    """(C,) int64: the index in ``names`` of each channel in the file's order
    (by name, as OpenEXR's channel list sorts them)."""
    return np.array(sorted(range(len(names)), key=lambda i: names[i].encode()), dtype=np.int64)


def _header(width: int, height: int, names, pixel_type: str, attributes: dict) -> bytes:
    code = PIXEL_TYPES[pixel_type][0]
    channels = b"".join(names[i].encode() + b"\0" + struct.pack("<iB3xii", code, 0, 1, 1) for i in channel_order(names))
    window = struct.pack("<4i", 0, 0, width - 1, height - 1)
    fields = {
        "channels": ("chlist", channels + b"\0"),
        "compression": ("compression", bytes([_ZIP_COMPRESSION])),
        "dataWindow": ("box2i", window),
        "displayWindow": ("box2i", window),
        "lineOrder": ("lineOrder", b"\0"),  # increasing y
        "pixelAspectRatio": ("float", struct.pack("<f", 1.0)),
        "screenWindowCenter": ("v2f", struct.pack("<2f", 0.0, 0.0)),
        "screenWindowWidth": ("float", struct.pack("<f", 1.0)),
    }
    for key, value in attributes.items():
        fields[key] = ("string", value.encode("utf-8"))
    body = b"".join(_attribute(k, *fields[k]) for k in sorted(fields, key=str.encode))
    return struct.pack("<ii", _MAGIC, _VERSION) + body + b"\0"


def write_exr(
    fh,
    width: int,
    height: int,
    names,
    pixel_type: str,
    chunk,
    *,
    attributes: dict,
    level: int,
    threads: int | None = None,
) -> None:
    """Write an EXR to the binary file ``fh``, opened at its start
    (seekable: the offset table is written last). ``chunk(y)`` returns the lines ``y .. y + 16`` (fewer
    at the bottom) as uint8, prepared for deflate: the raw bytes (line by
    line, channel by channel in :func:`channel_order`, little-endian) split
    into even and odd bytes and delta-coded
    (:func:`toonbake.kernels.exr_zip_chunk`; :func:`unprepare` undoes it).
    Chunks are made and deflated on ``threads`` threads (default: every
    core), a few ahead of the one being written, and written in order.
    The same inputs give the same bytes."""
    check(names, pixel_type, attributes, level)
    if width < 1 or height < 1:
        raise ValueError(f"an EXR holds at least 1x1 pixels, not {width}x{height}")
    base = fh.tell()
    if base != 0:
        raise ValueError("write_exr writes a whole file: fh must be at its start (the offsets are the file's)")
    header = _header(width, height, names, pixel_type, attributes)
    starts = range(0, height, LINES)
    fh.write(header)
    fh.write(bytes(8 * len(starts)))  # the offset table, filled in below
    offset = base + len(header) + 8 * len(starts)
    offsets = []

    def make(y: int) -> bytes:
        prepared = chunk(y)
        packed = deflate.compress(prepared, level)
        return packed if len(packed) < len(prepared) else unprepare(prepared).tobytes()

    workers = max(1, threads or min(os.cpu_count() or 1, _THREADS))
    with ThreadPoolExecutor(max_workers=workers) as pool:
        pending = deque()
        try:
            for y in starts:
                pending.append((y, pool.submit(make, y)))
                if len(pending) > 2 * workers:  # bounded: an 8192^2 map's chunks are not all held at once
                    offset = _put(fh, *_done(pending.popleft()), offset, offsets)
            while pending:
                offset = _put(fh, *_done(pending.popleft()), offset, offsets)
        except BaseException:
            for _, future in pending:
                future.cancel()  # the chunks not started: a failed write stops here
            raise
    end = fh.tell()
    fh.seek(base + len(header))
    fh.write(struct.pack(f"<{len(offsets)}Q", *offsets))
    fh.seek(end)


def unprepare(prepared: np.ndarray) -> np.ndarray:
    """The raw chunk bytes back from ZIP-prepared ones (OpenEXR stores a
    chunk raw where deflate does not shrink it): the deltas summed, modulo
    256, then the halves interleaved."""
    split = np.empty(len(prepared), np.uint8)
    split[0] = prepared[0]
    split[1:] = prepared[1:] - np.uint8(128)
    split = np.cumsum(split, dtype=np.uint8)  # modulo 256
    raw = np.empty_like(split)
    half = (len(split) + 1) // 2
    raw[0::2], raw[1::2] = split[:half], split[half:]
    return raw


def _done(item):
    y, future = item
    return y, future.result()


def _put(fh, y: int, data: bytes, offset: int, offsets: list) -> int:
    offsets.append(offset)
    fh.write(struct.pack("<ii", y, len(data)))
    fh.write(data)
    return offset + 8 + len(data)
