"""PNG files from filtered rows, deflated by ISA-L (:mod:`toonbake.deflate`).

Why not OpenImageIO's PNG writer (libpng): libpng deflates with zlib on one
thread, 0.5-0.6 s for a 2048^2 16-bit RGBA normal map on this project's
machine (about 50 MB/s), the largest single cost of writing a bake. ISA-L's
level 1 deflates the same rows in 0.11 s into a file 3% smaller
(bench/bench_io.py). What is written by hand is only the container: the
signature, IHDR, the colour-space chunks OpenImageIO writes for the two
encodings toonbake uses, one tEXt per attribute, IDAT and IEND, each with
its CRC (PNG 1.2, ISO/IEC 15948). Reading stays with OpenImageIO.
"""

from __future__ import annotations

import struct
import zlib

from toonbake import deflate

#: ISA-L deflate levels accepted (0 fastest, 3 smallest).
LEVELS = deflate.LEVELS
#: Bytes per IDAT chunk (any size is valid; decoders stream them alike).
_IDAT_BYTES = 1 << 18
_SIGNATURE = b"\x89PNG\r\n\x1a\n"
#: PNG colour types by channel count: grey, grey+alpha, RGB, RGBA.
_COLOUR_TYPE = {1: 0, 2: 4, 3: 2, 4: 6}
#: The chunks OpenImageIO writes for each encoding, which it reads back as
#: the same ``oiio:ColorSpace``: sRGB (rendering intent 3, as libpng's
#: ``png_set_sRGB_gAMA_and_cHRM`` there writes it) with its
#: gAMA 1/2.2 and cHRM (Rec. 709 primaries, D65) for fallback decoders, or
#: gAMA 1.0 for linear values.
_COLOUR_CHUNKS = {
    "srgb": (
        (b"sRGB", b"\x03"),
        (b"gAMA", struct.pack(">I", 45455)),
        (b"cHRM", struct.pack(">8I", 31270, 32900, 64000, 33000, 30000, 60000, 15000, 6000)),
    ),
    "linear": ((b"gAMA", struct.pack(">I", 100000)),),
}


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(body, zlib.crc32(kind)))


def check(channels: int, text: dict, level) -> None:
    """ValueError unless a PNG can hold ``channels`` and ``text``'s keys
    (keywords are 1-79 Latin-1 characters without NUL, PNG 1.2 section
    4.2.7) and ``level`` is one of :data:`LEVELS`."""
    if level not in LEVELS:
        raise ValueError(f"PNG compression must be one of {', '.join(map(str, LEVELS))}, not {level!r}")
    if channels not in _COLOUR_TYPE:
        raise ValueError(f"PNG holds 1 to 4 channels, not {channels}")
    for key in text:
        try:
            raw = str(key).encode("latin-1")
        except UnicodeEncodeError:
            raise ValueError(f"PNG text keyword {key!r} is not Latin-1") from None
        if not 1 <= len(raw) <= 79 or b"\0" in raw:
            raise ValueError(f"PNG text keyword {key!r} must be 1-79 characters without NUL")


def _text(key: str, value: str) -> bytes:
    """tEXt (Latin-1), or iTXt (its text UTF-8; the keyword is Latin-1 in
    both) for text Latin-1 cannot hold."""
    keyword = key.encode("latin-1")
    try:
        return _chunk(b"tEXt", keyword + b"\0" + value.encode("latin-1"))
    except UnicodeEncodeError:
        return _chunk(b"iTXt", keyword + b"\0\0\0\0\0" + value.encode("utf-8"))


def write_png(
    fh, width: int, height: int, channels: int, bits: int, strips, *, colorspace: str, text: dict, level: int
):
    """Write a PNG to the binary file ``fh``. ``strips`` yields the filtered
    scanlines (each row its filter-type byte, then the row's bytes) in
    order, as bytes-like objects; they are deflated as one zlib stream at
    ISA-L ``level`` and stored in IDAT chunks. ``text`` becomes tEXt chunks
    (iTXt for values Latin-1 cannot hold) in key order. The same inputs give
    the same bytes."""
    check(channels, text, level)
    fh.write(_SIGNATURE)
    fh.write(_chunk(b"IHDR", struct.pack(">IIBBBBB", width, height, bits, _COLOUR_TYPE[channels], 0, 0, 0)))
    for kind, body in _COLOUR_CHUNKS[colorspace]:
        fh.write(_chunk(kind, body))
    for key in sorted(text):
        fh.write(_text(key, str(text[key])))
    pending = bytearray()
    stream = deflate.compressobj(level)

    def flush(final: bool) -> None:
        while len(pending) >= _IDAT_BYTES or (final and pending):
            fh.write(_chunk(b"IDAT", bytes(pending[:_IDAT_BYTES])))
            del pending[:_IDAT_BYTES]

    for strip in strips:
        pending += stream.compress(strip)
        flush(False)
    pending += stream.flush()
    flush(True)
    fh.write(_chunk(b"IEND", b""))
