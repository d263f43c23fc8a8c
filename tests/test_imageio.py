import struct

import numpy as np
import pytest

from toonbake.errors import ImageError, OptionError
from toonbake.imageio import for_storage, linear_to_srgb, read_image, shaded_bits, srgb_to_linear, write_image


@pytest.mark.parametrize(
    "ext,dtype,tol",
    [("png", "uint16", 0.5 / 65535), ("png", "uint8", 0.5 / 255), ("exr", "float", 0), ("exr", "half", 1e-3)],
)
def test_round_trip_keeps_straight_alpha(tmp_path, ext, dtype, tol):
    rng = np.random.default_rng(0)
    px = rng.uniform(size=(5, 7, 4)).astype(np.float32)
    px[0, :, 3] = 0.0  # alpha 0 texels keep their RGB (no premultiplication)
    p = tmp_path / f"a.{ext}"
    write_image(p, px, dtype=dtype, attributes={"toonbake:kind": "atlas"})
    back = read_image(p)
    assert back.pixels.shape == px.shape
    assert np.abs(back.pixels - px).max() <= tol + 1e-7
    assert back.attributes["toonbake:kind"] == "atlas"


def test_writes_are_byte_identical(tmp_path):
    px = np.linspace(0, 1, 64 * 64 * 4, dtype=np.float32).reshape(64, 64, 4)
    for ext, dtype in (("exr", "float"), ("png", "uint16")):
        write_image(tmp_path / f"a.{ext}", px, dtype=dtype)
        write_image(tmp_path / f"b.{ext}", px, dtype=dtype)
        assert (tmp_path / f"a.{ext}").read_bytes() == (tmp_path / f"b.{ext}").read_bytes()
    assert "DateTime" not in read_image(tmp_path / "a.exr").attributes


def test_errors(tmp_path):
    with pytest.raises(ImageError, match="no such file"):
        read_image(tmp_path / "none.png")
    (tmp_path / "bad.png").write_bytes(b"not a png")
    with pytest.raises(ImageError, match="cannot read image"):
        read_image(tmp_path / "bad.png")
    with pytest.raises(ImageError, match="unknown image extension"):
        write_image(tmp_path / "x.bmpx", np.zeros((2, 2, 3), np.float32), dtype="uint8")


def test_srgb_transfer_round_trip():
    x = np.linspace(0, 1, 1001, dtype=np.float32)
    assert np.abs(srgb_to_linear(linear_to_srgb(x)) - x).max() < 1e-6
    assert abs(float(linear_to_srgb(np.float32(0.5))) - 0.7353569) < 1e-6


def test_no_normal_grey_survives_quantisation_as_zero(tmp_path):
    from toonbake.conventions import decode_normals, encode_normals

    px = np.zeros((1, 3, 3), np.float32)
    px[0, 0] = encode_normals(np.array([0.0, 0.0, 0.0]))
    px[0, 1] = encode_normals(np.array([0.6, 0.0, 0.8]))
    px[0, 2] = encode_normals(np.array([-1.0, 0.0, 0.0]))
    for dtype, ext in (("uint8", "png"), ("uint16", "png"), ("float", "exr")):
        write_image(tmp_path / f"n.{ext}", px, dtype=dtype)
        n = decode_normals(read_image(tmp_path / f"n.{ext}").pixels)
        assert np.array_equal(n[0, 0], [0, 0, 0])
        assert np.allclose(n[0, 1], [0.6, 0, 0.8], atol=5e-3) and np.allclose(n[0, 2], [-1, 0, 0], atol=5e-3)


def test_libpng_own_error_line_becomes_the_reason(tmp_path, capfd):
    import struct
    import zlib

    path = tmp_path / "n.png"
    write_image(path, np.full((8, 8, 3), 0.5, np.float32), dtype="uint8")
    data = path.read_bytes()
    # Corrupt the deflate stream but keep the chunk's CRC right, so libpng
    # (not the CRC check) meets it and prints "libpng error: ..." itself.
    pos = data.index(b"IDAT") - 4
    length = struct.unpack_from(">I", data, pos)[0]
    payload = bytearray(data[pos + 8 : pos + 8 + length])
    payload[2] ^= 0xFF
    chunk = (
        struct.pack(">I", length) + b"IDAT" + bytes(payload) + struct.pack(">I", zlib.crc32(b"IDAT" + bytes(payload)))
    )
    path.write_bytes(data[:pos] + chunk + data[pos + 12 + length :])
    capfd.readouterr()
    with pytest.raises(ImageError, match=r"n.png: cannot read image \(libpng error: "):
        read_image(path)
    assert capfd.readouterr().err == ""


# --- shaded images ------------------------------------------------------------------


@pytest.mark.parametrize(
    "path, bits, expected",
    [("a.png", None, 8), ("a.PNG", 16, 16), ("a.exr", None, 16), ("a.exr", 32, 32)],
)
def test_shaded_bits(path, bits, expected):
    assert shaded_bits(path, bits) == expected


@pytest.mark.parametrize(
    "path, bits, option", [("a.jpg", None, "path"), ("a", None, "path"), ("a.png", 32, "bits"), ("a.exr", 8, "bits")]
)
def test_shaded_bits_rejects(path, bits, option):
    with pytest.raises(OptionError, match=f"^{option}:"):
        shaded_bits(path, bits)


def test_exr_storage_is_linear_png_is_display():
    rgba = np.random.default_rng(2).random((3, 3, 4)).astype(np.float32)
    png, space = for_storage(rgba, "x.png")
    assert space == "srgb" and png is rgba
    exr, space = for_storage(rgba, "x.exr")
    assert space == "linear"
    np.testing.assert_array_equal(exr[..., :3], srgb_to_linear(rgba[..., :3]))
    np.testing.assert_array_equal(exr[..., 3], rgba[..., 3])


def _map(size=64):
    rng = np.random.default_rng(3)
    rgba = rng.uniform(size=(size, size, 4)).astype(np.float32)
    rgba[..., 3] = rgba[..., 3] > 0.3
    return rgba


def test_parallel_writes_equal_serial_ones_byte_for_byte(tmp_path):
    from toonbake.imageio import write_images

    pixels = _map()
    jobs = lambda d: [  # noqa: E731
        (d / "m.exr", pixels, {"dtype": "float"}),
        (d / "m.png", pixels, {"dtype": "uint16"}),
        (d / "h.exr", pixels, {"dtype": "half", "attributes": {"toonbake:kind": "atlas"}}),
    ]
    for d in ("serial", "a", "b"):
        (tmp_path / d).mkdir()
    write_images(jobs(tmp_path / "serial"), threads=1)
    write_images(jobs(tmp_path / "a"))
    write_images(jobs(tmp_path / "b"))
    for name in ("m.exr", "m.png", "h.exr"):
        serial = (tmp_path / "serial" / name).read_bytes()
        assert (tmp_path / "a" / name).read_bytes() == serial == (tmp_path / "b" / name).read_bytes()
    back = read_image(tmp_path / "a" / "m.exr").pixels
    assert np.array_equal(back, pixels)  # lossless float
    half = read_image(tmp_path / "a" / "h.exr").pixels
    assert np.abs(half - pixels).max() <= 2.0**-11  # half: 11 significant bits, values in [0, 1]


def test_parallel_write_errors_are_raised_after_every_write(tmp_path):
    from toonbake.imageio import write_images

    pixels = _map(8)
    with pytest.raises(ImageError, match="missing"):
        write_images(
            [
                (tmp_path / "missing" / "m.exr", pixels, {"dtype": "float"}),
                (tmp_path / "ok.png", pixels, {"dtype": "uint16"}),
            ]
        )
    assert (tmp_path / "ok.png").is_file()


@pytest.mark.parametrize("compression", ["zips", "piz", "zip:1"])
def test_exr_codecs_are_lossless_for_float(tmp_path, compression):
    pixels = _map()
    write_image(tmp_path / "m.exr", pixels, dtype="float", compression=compression)
    assert np.array_equal(read_image(tmp_path / "m.exr").pixels, pixels)
    assert read_image(tmp_path / "m.exr").attributes["compression"] == compression.split(":")[0]


def test_png_deflate_level_changes_size_not_pixels(tmp_path):
    pixels = np.tile(np.linspace(0, 1, 256, dtype=np.float32)[None, :, None], (64, 1, 4))
    sizes = {}
    for level in ("0", "3"):
        write_image(tmp_path / f"{level}.png", pixels, dtype="uint16", compression=level)
        sizes[level] = (tmp_path / f"{level}.png").stat().st_size
        assert np.array_equal(read_image(tmp_path / f"{level}.png").pixels, read_image(tmp_path / "0.png").pixels)
    assert sizes["3"] != sizes["0"]  # ISA-L level 3 is not always smaller on tiny inputs
    for bad in ("4", "9", "fast"):
        with pytest.raises(ValueError, match="PNG compression must be one of 0, 1, 2, 3"):
            write_image(tmp_path / "bad.png", pixels, dtype="uint16", compression=bad)


def _png_chunks(data: bytes) -> list:
    """(type, body) of each chunk of a PNG, checking every CRC."""
    import struct
    import zlib

    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    chunks, i = [], 8
    while i < len(data):
        (n,) = struct.unpack(">I", data[i : i + 4])
        kind, body = data[i + 4 : i + 8], data[i + 8 : i + 8 + n]
        assert struct.unpack(">I", data[i + 8 + n : i + 12 + n])[0] == zlib.crc32(kind + body)
        chunks.append((kind, body))
        i += 12 + n
    return chunks


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
@pytest.mark.parametrize("dtype", ["uint8", "uint16"])
@pytest.mark.parametrize("colorspace", ["srgb", "linear"])
def test_png_is_what_decoders_read(tmp_path, channels, dtype, colorspace):
    """The hand-assembled PNG (toonbake.pngfile) decodes, in OpenImageIO and
    independently in Pillow and zlib, to exactly the quantised values, with
    its colour space and text attributes (Latin-1 and not) read back as
    written, in strips of rows that cross the 16-bit samples' byte order."""
    import zlib

    from PIL import Image as PILImage

    from toonbake import imageio

    rng = np.random.default_rng(channels)
    pixels = rng.uniform(-0.1, 1.1, (37, 23, channels)).astype(np.float32)
    pixels[0, 0, 0] = np.nan
    maxval = imageio._MAXVAL[dtype]
    want = np.rint(np.clip(np.nan_to_num(pixels, nan=0.0), 0, 1) * np.float32(maxval))
    path = tmp_path / "a.png"
    attrs = {"toonbake:kind": "atlas", "Software": "toonbake", "note": "ünïcode €"}
    old = imageio._STRIP_VALUES
    imageio._STRIP_VALUES = 5 * 23 * channels  # 5-row strips: the "up" filter crosses strips
    try:
        write_image(path, pixels, dtype=dtype, colorspace=colorspace, attributes=attrs)
    finally:
        imageio._STRIP_VALUES = old
    back = read_image(path)
    assert np.array_equal(np.rint(back.pixels * maxval), want)
    assert back.bits == (16 if dtype == "uint16" else 8)
    assert back.attributes["oiio:ColorSpace"] == imageio.COLORSPACES[colorspace]
    assert {k: back.attributes[k] for k in attrs} == attrs
    # The same through decoders that are not OpenImageIO: zlib and the filter by hand, and Pillow.
    chunks = _png_chunks(path.read_bytes())
    assert [k for k, _ in chunks][0] == b"IHDR" and chunks[-1] == (b"IEND", b"")
    raw = np.frombuffer(zlib.decompress(b"".join(b for k, b in chunks if k == b"IDAT")), np.uint8)
    rows = raw.reshape(37, -1)
    assert (rows[:, 0] == 2).all()  # the "up" filter on every row
    rows = np.cumsum(rows[:, 1:], axis=0, dtype=np.uint8)  # undo "up": running sums modulo 256
    decoded = rows.view(">u2" if dtype == "uint16" else np.uint8).reshape(37, 23, channels)
    assert np.array_equal(decoded, want)
    if dtype == "uint8":  # Pillow reads 16-bit colour as 8-bit
        img = PILImage.open(path)
        assert np.array_equal(np.asarray(img).reshape(37, 23, channels), want)


def _numpy_form(call):
    """``call()`` with imageio's compiled row and chunk kernels out of reach
    (its numpy forms taken instead)."""
    from toonbake import imageio

    old = imageio._COMPILED_QUANTIZE
    imageio._COMPILED_QUANTIZE = 1 << 62
    try:
        return call()
    finally:
        imageio._COMPILED_QUANTIZE = old


def test_png_rows_compiled_are_the_numpy_bytes():
    """png_rows' compiled kernel (taken where the bake loaded numba) writes
    the numpy form's bytes, for a first strip and for one that re-quantises
    the row above."""
    import toonbake.kernels  # noqa: F401
    from toonbake import imageio

    rng = np.random.default_rng(3)
    pixels = rng.uniform(-0.2, 1.2, (300, 120, 4)).astype(np.float32)
    pixels.reshape(-1)[:5] = [np.nan, np.inf, -np.inf, 0.5 / 65535, 1.5 / 255]
    for dtype in ("uint8", "uint16"):
        for first, count in ((0, 300), (0, 150), (150, 150), (1, 299)):
            compiled = imageio.png_rows(pixels, first, count, dtype)
            plain = _numpy_form(lambda: imageio.png_rows(pixels, first, count, dtype))
            assert compiled.dtype == plain.dtype == np.uint8 and np.array_equal(compiled, plain), (dtype, first)


@pytest.mark.parametrize("dtype", ["uint8", "uint16", "float"])
def test_quantize_compiled_is_the_numpy_form(dtype):
    """The compiled loop (taken where numba is loaded) gives numpy's values
    exactly: NaN and -inf to 0, +inf and > 1 to the top, ties of rint to even."""
    import toonbake.kernels  # noqa: F401  (loaded: quantize takes the compiled loop)
    from toonbake import imageio

    rng = np.random.default_rng(7)
    pixels = rng.uniform(-0.2, 1.2, (300, 300, 4)).astype(np.float32)
    maxval = 255 if dtype == "uint8" else 65535
    pixels.reshape(-1)[:8] = [np.nan, np.inf, -np.inf, -0.0, 0.5 / maxval, 1.5 / maxval, 1.0, 0.0]
    assert pixels.size >= imageio._COMPILED_QUANTIZE
    got = imageio.quantize(pixels, dtype)
    finite = np.nan_to_num(pixels, nan=0.0)
    want = finite if dtype == "float" else np.rint(np.clip(finite, 0.0, 1.0) * np.float32(maxval)).astype(got.dtype)
    assert got.dtype == want.dtype and np.array_equal(got, want)
    clean = np.clip(np.nan_to_num(pixels), 0, 1)
    assert np.array_equal(imageio.quantize(clean, "float"), clean)


def test_png_the_compiled_rows_decode_to_the_values(tmp_path):
    """A map large enough for the compiled row kernel (the bake's path),
    written through toonbake.pngfile in several strips, reads back as the
    quantised values."""
    import toonbake.kernels  # noqa: F401  (loaded: png_rows takes the compiled kernel)
    from toonbake import imageio

    rng = np.random.default_rng(5)
    pixels = rng.uniform(-0.1, 1.1, (300, 257, 4)).astype(np.float32)
    assert pixels[:100].size >= imageio._COMPILED_QUANTIZE
    old = imageio._STRIP_VALUES
    imageio._STRIP_VALUES = 100 * 257 * 4
    try:
        write_image(tmp_path / "big.png", pixels, dtype="uint16")
    finally:
        imageio._STRIP_VALUES = old
    want = np.rint(np.clip(pixels, 0, 1) * np.float32(65535))
    assert np.array_equal(np.rint(read_image(tmp_path / "big.png").pixels * 65535), want)


@pytest.mark.parametrize(
    "channels,attributes,match",
    [
        (5, {}, "1 to 4 channels"),
        (3, {"k€y": "v"}, "not Latin-1"),
        (3, {"": "v"}, "1-79"),
        (3, {"a" * 80: "v"}, "1-79"),
    ],
)
def test_png_refuses_what_it_cannot_hold_before_writing(tmp_path, channels, attributes, match):
    with pytest.raises(ValueError, match=match):
        write_image(tmp_path / "x.png", np.zeros((4, 4, channels), np.float32), dtype="uint8", attributes=attributes)
    assert not (tmp_path / "x.png").exists()


def _exr_chunks(data: bytes):
    """An EXR's header attributes {name: (type, value bytes)} and its chunks
    [(y, stored bytes)], parsed by hand (OpenEXR file layout)."""
    assert struct.unpack("<ii", data[:8]) == (20000630, 2)
    i, header = 8, {}
    while data[i] != 0:
        end = data.index(b"\0", i)
        name = data[i:end].decode()
        i = end + 1
        end = data.index(b"\0", i)
        kind = data[i:end].decode()
        (size,) = struct.unpack("<i", data[end + 1 : end + 5])
        header[name] = (kind, data[end + 5 : end + 5 + size])
        i = end + 5 + size
    i += 1
    x0, y0, x1, y1 = struct.unpack("<4i", header["dataWindow"][1])
    count = (y1 - y0 + 16) // 16
    offsets = struct.unpack(f"<{count}Q", data[i : i + 8 * count])
    chunks = []
    for offset in offsets:
        y, size = struct.unpack("<ii", data[offset : offset + 8])
        chunks.append((y, data[offset + 8 : offset + 8 + size]))
    return header, chunks


@pytest.mark.parametrize("channels", [1, 2, 3, 4])
@pytest.mark.parametrize("dtype", ["half", "float"])
def test_exr_is_what_openexr_writes(tmp_path, channels, dtype):
    """The hand-assembled EXR (toonbake.exrfile) reads back in OpenImageIO
    (OpenEXR's reader) as exactly the file OpenImageIO's own writer makes
    of the same pixels: the same values (NaN and infinities replaced as
    quantize does, floats past half's range as infinities), channel names,
    colour space and attributes; and zlib with the ZIP predictor undone by
    hand decodes it to the same samples."""
    import zlib

    from toonbake import imageio

    rng = np.random.default_rng(channels)
    # Smooth (deflate shrinks it) and rough: 37 lines, so the last chunk is short.
    pixels = (np.linspace(-2, 3, 37 * 21 * channels).reshape(37, 21, channels)).astype(np.float32)
    pixels[20:] = rng.uniform(-2, 3, (17, 21, channels))
    pixels.reshape(-1)[:6] = [np.nan, np.inf, -np.inf, 1e6, 1e-9, -0.0]
    attrs = {"toonbake:kind": "atlas", "Software": "toonbake", "toonbake:note": "ünïcode €"}
    for colorspace in ("linear", "srgb"):
        ours, theirs = tmp_path / f"ours.{colorspace}.exr", tmp_path / f"theirs.{colorspace}.exr"
        write_image(ours, pixels, dtype=dtype, colorspace=colorspace, attributes=attrs)
        write_image(theirs, pixels, dtype=dtype, colorspace=colorspace, attributes=attrs, compression="zip")
        a, b = read_image(ours), read_image(theirs)
        assert np.array_equal(a.pixels, b.pixels) and a.bits == b.bits == (16 if dtype == "half" else 32)
        del a.attributes["oiio:SourcePath"], b.attributes["oiio:SourcePath"]
        assert a.attributes == b.attributes
        assert a.attributes["oiio:ColorSpace"] == imageio.COLORSPACES[colorspace]
    header, chunks = _exr_chunks(ours.read_bytes())
    names = imageio._EXR_NAMES[channels]
    assert header["compression"] == ("compression", b"\x03")
    assert [y for y, _ in chunks] == [0, 16, 32]
    with np.errstate(over="ignore"):
        want = imageio.quantize(pixels, dtype).astype("<f2" if dtype == "half" else "<f4")
    order = sorted(range(channels), key=lambda c: names[c])
    deflated = 0
    for y, stored in chunks:
        lines = want[y : y + 16]
        if len(stored) == lines.nbytes:  # not smaller deflated: stored raw, as OpenEXR does
            raw = np.frombuffer(stored, np.uint8)
        else:
            deflated += 1
            split = np.frombuffer(zlib.decompress(stored), np.uint8)
            split = np.cumsum(np.concatenate([split[:1], split[1:] - np.uint8(128)]), dtype=np.uint8)
            raw = np.empty_like(split)
            raw[0::2], raw[1::2] = split[: len(split) // 2], split[len(split) // 2 :]
        planar = raw.view(lines.dtype).reshape(len(lines), channels, 21)
        assert np.array_equal(planar.transpose(0, 2, 1), lines[:, :, order]), y
    assert deflated >= 1


def test_exr_chunks_compiled_are_the_numpy_bytes():
    """exr_chunk's compiled kernel (taken where the bake loaded numba) gives
    the numpy form's bytes, for float and half, full and short chunks."""
    import toonbake.kernels  # noqa: F401
    from toonbake import exrfile, imageio

    rng = np.random.default_rng(4)
    pixels = rng.uniform(-1, 2, (40, 300, 4)).astype(np.float32)
    order = exrfile.channel_order(imageio._EXR_NAMES[4])
    for dtype in ("half", "float"):
        for first in (0, 16, 32):
            compiled = imageio.exr_chunk(pixels, first, order, dtype)
            plain = _numpy_form(lambda: imageio.exr_chunk(pixels, first, order, dtype))
            assert compiled.dtype == plain.dtype == np.uint8 and np.array_equal(compiled, plain), (dtype, first)
            # unprepare undoes it: the raw chunk starts with channel A's samples of the first line.
            a = pixels[first, :, 3].astype("<f2" if dtype == "half" else "<f4").view(np.uint8)
            assert np.array_equal(exrfile.unprepare(compiled)[: len(a)], a)


def test_exr_incompressible_chunks_are_stored_raw(tmp_path):
    """Noise does not deflate smaller: those chunks are stored raw, as
    OpenEXR stores them, and still read back bit for bit."""
    rng = np.random.default_rng(9)
    pixels = rng.integers(0, 2**32, (32, 64, 4), dtype=np.uint64).astype(np.uint32).view(np.float32)
    pixels = np.where(np.isfinite(pixels), pixels, 0).astype(np.float32)
    write_image(tmp_path / "noise.exr", pixels, dtype="float")
    _, chunks = _exr_chunks((tmp_path / "noise.exr").read_bytes())
    assert all(len(stored) == 16 * 64 * 4 * 4 for _, stored in chunks)  # raw: exactly the samples' bytes
    assert np.array_equal(read_image(tmp_path / "noise.exr").pixels.view(np.uint32), pixels.view(np.uint32))


def test_exr_bytes_do_not_depend_on_threads(tmp_path):
    """The same file whether the chunks deflate on one thread or several,
    and run to run."""
    from toonbake import exrfile, imageio

    pixels = np.random.default_rng(2).uniform(0, 1, (100, 50, 4)).astype(np.float32)
    order = exrfile.channel_order(imageio._EXR_NAMES[4])
    outputs = []
    for threads in (1, 2, 3, 2):
        with open(tmp_path / f"{len(outputs)}.exr", "wb") as fh:
            exrfile.write_exr(
                fh,
                50,
                100,
                imageio._EXR_NAMES[4],
                "float",
                lambda y: imageio.exr_chunk(pixels, y, order, "float"),
                attributes={"toonbake:kind": "x"},
                level=imageio.EXR_LEVEL,
                threads=threads,
            )
        outputs.append((tmp_path / f"{len(outputs)}.exr").read_bytes())
    assert all(o == outputs[0] for o in outputs)


def test_exr_names_openimageio_would_change_go_through_it(tmp_path):
    """Attributes OpenImageIO renames (ImageDescription -> comments) or a
    codec asked for by name keep OpenImageIO's writer, so such files are
    still what it writes; toonbake's own are written by toonbake.exrfile."""
    from toonbake import imageio

    assert imageio._native_exr(4, "float", {"toonbake:kind": "a", "Software": "s"}, None)
    assert not imageio._native_exr(4, "float", {"ImageDescription": "a"}, None)
    assert not imageio._native_exr(4, "float", {}, "piz")
    assert not imageio._native_exr(5, "float", {}, None)
    assert not imageio._native_exr(4, "uint16", {}, None)
    assert not imageio._native_exr(4, "float", {"toonbake:" + "x" * 30: "a"}, None)
    write_image(
        tmp_path / "d.exr", np.zeros((4, 4, 3), np.float32), dtype="half", attributes={"ImageDescription": "hi"}
    )
    assert read_image(tmp_path / "d.exr").attributes["ImageDescription"] == "hi"


@pytest.mark.parametrize(
    "names,pixel_type,attributes,level,match",
    [
        (("R",), "float", {}, 7, "level"),
        (("R",), "uint", {}, 2, "pixel type"),
        (("R", "R"), "float", {}, 2, "distinct"),
        (("R",), "float", {"a" * 32: "v"}, 2, "1-31"),
        (("R",), "float", {"k": 3}, 2, "string"),
    ],
)
def test_exrfile_refuses_what_it_cannot_write(tmp_path, names, pixel_type, attributes, level, match):
    from toonbake import exrfile

    with pytest.raises(ValueError, match=match):
        exrfile.check(names, pixel_type, attributes, level)


@pytest.mark.parametrize("shape", [(0, 4, 4), (4, 0, 4)])
def test_an_empty_exr_is_an_error_and_no_file(tmp_path, shape):
    with pytest.raises(ImageError, match="at least 1x1"):
        write_image(tmp_path / "e.exr", np.zeros(shape, np.float32), dtype="float")
    assert not (tmp_path / "e.exr").exists()
