"""Image files through OpenImageIO: the only module that imports it (PNG
files and the default EXRs are written by :mod:`toonbake.pngfile` and
:mod:`toonbake.exrfile`, and every file is read here).

OpenImageIO does not raise: ``create`` returns None, ``open``/``write_image``
return False and the reason waits in ``geterror()``. Those become
:class:`~toonbake.errors.ImageError` here. Two more quirks are handled here:

* PNG alpha is *associated* by default (pixels are premultiplied on read and
  un-premultiplied on write), which destroys the RGB of alpha-0 gutter texels
  of a normal map. Every read and write here sets ``oiio:UnassociatedAlpha``
  (PNG stores straight alpha, as toonbake.pngfile writes it).
* libpng reports some failures itself with ``fprintf(stderr, ...)`` before
  OpenImageIO sees them (a corrupt deflate stream: "libpng error: IDAT:
  invalid distance too far back"), a stray second line beside the command's
  one error line. Reads run with the process's stderr (file descriptor 2)
  caught, and what the native code wrote there becomes the error's reason.
* A header string attribute that is not UTF-8 (a corrupt or foreign EXR
  header) makes the binding raise UnicodeDecodeError; such attributes are
  left out of :attr:`Image.attributes`. The same goes for an error message
  quoting such a string: it is read by :func:`_error_lines`.
* The OpenEXR writer stamps the current ``DateTime`` into the header; outputs
  must be byte-identical between runs, so it is set empty (not written).

Pixels cross this module's boundary as float32 ``(H, W, C)`` arrays, row 0
at the top (see :mod:`toonbake.conventions`). Quantisation to 8/16 bits and
the sRGB transfer function live here and nowhere else.
"""

from __future__ import annotations

import contextlib
import os
import sys
import tempfile
from dataclasses import dataclass, field

import numpy as np
import OpenImageIO as oiio

from toonbake.errors import ImageError, InputError, OptionError
from toonbake.textures import check_normal_map, plane, texel_map

#: Pixel types by name, for :func:`write_image`.
PIXEL_TYPES = {
    "uint8": oiio.UINT8,
    "uint16": oiio.UINT16,
    "half": oiio.HALF,
    "float": oiio.FLOAT,
}
_MAXVAL = {"uint8": 255.0, "uint16": 65535.0}
#: Pixel values from which :func:`quantize` runs its compiled loop (where numba is loaded anyway).
_COMPILED_QUANTIZE = 1 << 16

#: EXR codec when OpenImageIO writes the file (a codec asked for by name,
#: see :func:`_native_exr`): lossless ZIP (16-scanline blocks). zips, piz
#: and rle are slower or larger (bench/bench_io.py); OpenImageIO does not
#: pass a zip level on (zip:1, 2, 4 and 6 give the same file).
EXR_COMPRESSION = "zip"
#: ISA-L deflate level of the EXRs :mod:`toonbake.exrfile` writes (the
#: default): on a 2048^2 float normal map, level 2 takes 0.19 s on two
#: threads and gives a file 1% larger than OpenImageIO's 0.58 s one; level
#: 1 is no faster and 1.5% larger, 3 is 1.6x slower for 0.003% (bench/bench_io.py).
EXR_LEVEL = 2
#: PNG deflate level (ISA-L's 0-3, :mod:`toonbake.pngfile`), with the "up"
#: filter (bench/bench_io.py).
PNG_LEVEL = 1

#: Values per strip when integer images are quantised and written by rows.
_STRIP_VALUES = 1 << 22

#: Extensions toonbake writes, by what they hold.
FORMATS = {".png": "png", ".exr": "openexr", ".tif": "tiff", ".tiff": "tiff"}

#: ``oiio:ColorSpace`` names for the two encodings toonbake writes.
COLORSPACES = {"srgb": "srgb_rec709_scene", "linear": "lin_rec709_scene"}


@dataclass(frozen=True)
class Image:
    """A decoded image: ``pixels`` float32 ``(H, W, C)`` as stored (no colour
    conversion, straight alpha) and the header attributes as strings."""

    pixels: np.ndarray
    attributes: dict = field(default_factory=dict)
    bits: int = 32

    @property
    def height(self) -> int:
        return self.pixels.shape[0]

    @property
    def width(self) -> int:
        return self.pixels.shape[1]


def _config() -> oiio.ImageSpec:
    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)
    return config


@contextlib.contextmanager
def _native_stderr(sink: list):
    """Catch what native code writes to file descriptor 2 while the block
    runs; its lines are appended to ``sink``. (Python's own sys.stderr is
    left alone: this is for C libraries that print.)"""
    sys.stderr.flush()  # Python's pending text belongs to the real stderr
    try:
        saved = os.dup(2)
    except OSError:  # no stderr at all: nothing to catch
        yield
        return
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            yield
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            caught.seek(0)
            sink.extend(line.strip() for line in caught.read().decode("utf-8", "replace").splitlines() if line.strip())


def _attributes(spec) -> dict:
    attributes = {}
    for a in spec.extra_attribs:
        try:
            attributes[a.name] = a.value
        except UnicodeDecodeError:  # see the module notes
            continue
    return attributes


def _error_lines(buf) -> list[str]:
    """``buf.geterror()`` as lines, even when it quotes non-UTF-8 header bytes."""
    try:
        return buf.geterror().splitlines()
    except UnicodeDecodeError:
        return ["a header string is not valid UTF-8 text"]


def read_image(path: str | os.PathLike) -> Image:
    """Read an image file; raise ImageError naming the file if it cannot.

    Parameters
    ----------
    path : str or os.PathLike
        Any format OpenImageIO reads (PNG, EXR, TIFF, JPEG, ...).

    Returns
    -------
    Image
        ``pixels`` float32 ``(H, W, C)`` as stored (integer formats scaled
        to [0, 1], no colour conversion, straight alpha), the header
        ``attributes`` and the stored ``bits`` per channel.

    Examples
    --------
    >>> import os, tempfile, numpy as np, toonbake
    >>> path = os.path.join(tempfile.mkdtemp(), "ramp.png")
    >>> toonbake.write_image(path, np.float32([[[0.0], [0.5], [1.0]]]), dtype="uint8")
    >>> image = toonbake.read_image(path)
    >>> image.pixels.shape, image.bits, (image.pixels[0, :, 0] * 255).round().tolist()
    ((1, 3, 1), 8, [0.0, 128.0, 255.0])
    """
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise ImageError(f"{path}: no such file")
    printed: list[str] = []
    with _native_stderr(printed):
        buf = oiio.ImageBuf(path, 0, 0, _config())
        ok = not buf.has_error and buf.read(force=True) and not buf.has_error
        if ok:
            spec = buf.spec()
            pixels = buf.get_pixels(oiio.FLOAT) if spec.width > 0 and spec.height > 0 and spec.nchannels > 0 else None
    if not ok:
        # libpng's own line says more than OpenImageIO's "PNG library error".
        reason = printed + _error_lines(buf)
        raise ImageError(
            f"{path}: cannot read image ({reason[0] if printed else reason[-1] if reason else 'unknown format'})"
        )
    if spec.width <= 0 or spec.height <= 0 or spec.nchannels <= 0:
        raise ImageError(f"{path}: image is empty")
    if pixels is None or buf.has_error:
        reason = printed + _error_lines(buf)
        raise ImageError(f"{path}: cannot decode pixels ({reason[0] if reason else 'unknown error'})")
    pixels = np.asarray(pixels, dtype=np.float32).reshape(spec.height, spec.width, spec.nchannels)
    bits = {oiio.UINT8: 8, oiio.UINT16: 16, oiio.HALF: 16}.get(spec.format.basetype, 32)
    return Image(pixels=pixels, attributes=_attributes(spec), bits=bits)


def read_image_bytes(data: bytes, *, source: str) -> Image:
    """Read an image file's bytes (an image embedded in a glTF); ImageError
    naming ``source``. OpenImageIO reads files: the bytes go through a
    temporary one, whose name is replaced by ``source`` in errors."""
    # By signature: OpenImageIO picks its reader by the file's extension.
    signatures = {b"\x89PNG": ".png", b"\xff\xd8": ".jpg", b"v/1\x01": ".exr"}
    suffix = next((ext for magic, ext in signatures.items() if data.startswith(magic)), "")
    with tempfile.TemporaryDirectory() as folder:
        path = os.path.join(folder, "image" + suffix)
        with open(path, "wb") as fh:
            fh.write(data)
        try:
            return read_image(path)
        except ImageError as exc:
            raise ImageError(str(exc).replace(path, source)) from None


def format_for(path: str | os.PathLike) -> str:
    """OpenImageIO format name for an output path, by its extension."""
    ext = os.path.splitext(os.fspath(path))[1].lower()
    try:
        return FORMATS[ext]
    except KeyError:
        raise ImageError(
            f"{os.fspath(path)}: unknown image extension {ext or '(none)'!r}; use one of {', '.join(sorted(FORMATS))}"
        ) from None


def quantize(pixels: np.ndarray, dtype: str) -> np.ndarray:
    """float [0, 1] to the stored integer type (round to nearest), or float
    types unchanged. NaN becomes 0 (and infinities the largest floats)."""
    pixels = np.asarray(pixels, dtype=np.float32)
    if dtype not in _MAXVAL and np.isfinite(pixels.min(initial=0.0)) and np.isfinite(pixels.max(initial=0.0)):
        return pixels  # nothing to replace (min/max see NaN and inf): no copy of a whole map
    if dtype in _MAXVAL and pixels.size >= _COMPILED_QUANTIZE and "toonbake.kernels" in sys.modules:
        # The bake has the compiled loops loaded: one pass, the same values.
        from toonbake.kernels import quantize_unit

        out = np.empty(pixels.shape, np.uint8 if dtype == "uint8" else np.uint16)
        quantize_unit(np.ascontiguousarray(pixels).reshape(-1), np.float32(_MAXVAL[dtype]), out.reshape(-1))
        return out
    pixels = np.nan_to_num(pixels, nan=0.0)
    if dtype in _MAXVAL:
        scaled = np.rint(np.clip(pixels, 0.0, 1.0) * _MAXVAL[dtype])
        return scaled.astype(np.uint8 if dtype == "uint8" else np.uint16)
    return pixels


def write_image(
    path: str | os.PathLike,
    pixels: np.ndarray,
    *,
    dtype: str,
    colorspace: str = "linear",
    attributes: dict | None = None,
    format: str | None = None,
    compression: str | None = None,
) -> None:
    """Write ``pixels`` (float32 ``(H, W, C)``, values as they are to be
    stored) to ``path``. ``dtype`` is one of :data:`PIXEL_TYPES`;
    ``colorspace`` (``"srgb"`` or ``"linear"``) only tags the file: encode
    with :func:`linear_to_srgb` first where needed. ``format`` defaults to the
    one implied by the path's extension. Alpha is stored straight.

    Parameters
    ----------
    path : str or os.PathLike
        ``.png``, ``.exr``, ``.tif`` or ``.tiff`` (:data:`FORMATS`).
    pixels : (H, W[, C]) float32
        Row 0 at the top; [0, 1] for the integer types (clipped, rounded to
        nearest, NaN stored as 0).
    dtype : str
        ``"uint8"``, ``"uint16"``, ``"half"`` or ``"float"``; PNG holds the
        integer types only.
    colorspace : str
        The tag: ``"linear"`` or ``"srgb"``.
    attributes : dict or None
        Header attributes to add (``toonbake:kind``, ...), written as strings.
    format : str or None
        An OpenImageIO format name instead of the extension's.
    compression : str or None
        The EXR codec (``"zip"``, ``"zips"``, ``"piz"``, ...: OpenImageIO
        writes the file) or the PNG deflate level (ISA-L's ``"0"`` to
        ``"3"``; others are a ValueError); None for the defaults: EXR ZIP
        deflated by ISA-L at :data:`EXR_LEVEL` (:mod:`toonbake.exrfile`),
        PNG at :data:`PNG_LEVEL`.

    Returns
    -------
    None
        ImageError naming the file when it cannot be written.

    Examples
    --------
    >>> import os, tempfile, numpy as np, toonbake
    >>> path = os.path.join(tempfile.mkdtemp(), "coverage.exr")
    >>> toonbake.write_image(path, np.ones((2, 2, 1), np.float32), dtype="half", attributes={"toonbake:kind": "atlas"})
    >>> toonbake.read_image(path).attributes["toonbake:kind"]
    'atlas'
    """
    path = os.fspath(path)
    pixels = np.asarray(pixels)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    height, width, channels = pixels.shape
    if dtype not in PIXEL_TYPES:
        raise ValueError(f"dtype must be one of {sorted(PIXEL_TYPES)}, not {dtype!r}")
    fmt = format or format_for(path)
    if fmt == "png" and dtype not in _MAXVAL:
        raise ValueError("PNG holds uint8 or uint16 pixels only")
    spec = oiio.ImageSpec(width, height, channels, PIXEL_TYPES[dtype])
    spec.attribute("oiio:UnassociatedAlpha", 1)
    spec.attribute("oiio:ColorSpace", COLORSPACES[colorspace])
    if channels == 4:
        spec.channelnames = ("R", "G", "B", "A")
        spec.alpha_channel = 3
    if fmt == "openexr":
        spec.attribute("compression", compression or EXR_COMPRESSION)
        spec.attribute("DateTime", "")
    if fmt == "png":
        _write_png(path, pixels, dtype, colorspace, attributes, compression)
        return
    if fmt == "openexr" and _native_exr(channels, dtype, attributes, compression, (height, width)):
        _write_exr(path, pixels, dtype, colorspace, attributes)
        return
    for key, value in sorted((attributes or {}).items()):
        spec.attribute(key, str(value))
    out = oiio.ImageOutput.create(fmt)
    if out is None:
        raise ImageError(f"{path}: cannot create a {fmt} writer ({oiio.geterror()})")
    try:
        if not out.open(path, spec):
            raise ImageError(f"{path}: cannot open for writing ({out.geterror()})")
        if not out.write_image(np.ascontiguousarray(quantize(pixels, dtype))):
            raise ImageError(f"{path}: cannot write image ({out.geterror()})")
    finally:
        closed = out.close()
    if not closed:
        raise ImageError(f"{path}: cannot finish writing ({out.geterror()})")


def png_rows(pixels: np.ndarray, first: int, count: int, dtype: str) -> np.ndarray:
    """PNG scanlines ``first .. first + count`` of ``pixels`` ((H, W, C)
    float [0, 1]) as ``dtype`` ("uint8" or "uint16"), "up"-filtered: a
    ``(count, 1 + W*C*bytes)`` uint8 array, each row the filter byte 2 and
    then its big-endian samples, as :func:`quantize` rounds them, minus the
    row above's bytes modulo 256. "Up" costs next to nothing and on smooth
    maps deflates as well as libpng's adaptive choice, which took ~3 s on a
    2048^2 16-bit map. Compiled where the bake has numba loaded, numpy
    otherwise: the same bytes (tests/test_imageio.py)."""
    lo = max(first - 1, 0)
    block = np.asarray(pixels[lo : first + count], dtype=np.float32)
    height = len(block)
    block = block.reshape(height, -1)
    wide = dtype == "uint16"
    out = np.empty((count, 1 + block.shape[1] * (2 if wide else 1)), np.uint8)
    if block.size >= _COMPILED_QUANTIZE and "toonbake.kernels" in sys.modules:
        from toonbake.kernels import png_up_rows

        png_up_rows(np.ascontiguousarray(block), first - lo, np.float32(_MAXVAL[dtype]), wide, out)
        return out
    q = quantize(block, dtype)
    raw = q.astype(">u2" if wide else np.uint8).view(np.uint8).reshape(height, -1)
    out[:, 0] = 2
    out[:, 1:] = raw[first - lo :]
    if first - lo:
        out[:, 1:] -= raw[:count]
    elif count > 1:
        out[1:, 1:] -= raw[: count - 1]
    return out


def _write_png(path: str, pixels: np.ndarray, dtype: str, colorspace: str, attributes, compression) -> None:
    """:func:`write_image` for PNG, in strips of rows (no whole-map integer
    or float copies of an 8192^2 map), through :mod:`toonbake.pngfile`."""
    from toonbake import pngfile

    height, width, channels = pixels.shape
    try:
        level = PNG_LEVEL if compression is None else int(compression)
    except ValueError:
        level = compression  # not a level: check names it
    text = {key: str(value) for key, value in (attributes or {}).items()}
    pngfile.check(channels, text, level)  # before the file is opened: nothing half-written
    rows = max(1, _STRIP_VALUES // max(1, width * channels))
    strips = (png_rows(pixels, y, min(rows, height - y), dtype) for y in range(0, height, rows))
    try:
        with open(path, "wb") as fh:
            pngfile.write_png(
                fh,
                width,
                height,
                channels,
                16 if dtype == "uint16" else 8,
                strips,
                colorspace=colorspace,
                text=text,
                level=level,
            )
    except OSError as e:
        raise ImageError(f"{path}: cannot write image ({e.strerror or e})") from None


#: Channel names OpenImageIO gives 1 to 4 channels (for :func:`_write_exr`).
_EXR_NAMES = {1: ("Y",), 2: ("R", "G"), 3: ("R", "G", "B"), 4: ("R", "G", "B", "A")}


def _native_exr(channels: int, dtype: str, attributes, compression, shape=(1, 1)) -> bool:
    """Whether :mod:`toonbake.exrfile` writes this EXR: the default codec
    (any other one asked for is OpenImageIO's), float or half, 1-4
    channels, and attributes OpenImageIO would store as plain strings under
    their own names (toonbake's and ``Software``; it renames or drops some
    others, so those files stay its own)."""
    if compression is not None or dtype not in ("half", "float") or channels not in _EXR_NAMES:
        return False
    if min(shape) < 1:
        return False  # OpenImageIO refuses an empty image, before it opens the file
    return all(
        (key == "Software" or key.startswith("toonbake:")) and len(key.encode()) <= 31 for key in attributes or {}
    )


def exr_chunk(pixels: np.ndarray, first: int, order: np.ndarray, dtype: str) -> np.ndarray:
    """The EXR scanlines ``first .. first + 16`` of ``pixels`` ((H, W, C)
    float32 as stored) as :mod:`toonbake.exrfile` deflates them: uint8, the
    lines channel by channel in ``order``, samples little-endian float or
    half, prepared for ZIP (even bytes, odd bytes, byte deltas + 128).
    Compiled where the bake has numba loaded, numpy otherwise: the same
    bytes (tests/test_imageio.py)."""
    from toonbake.exrfile import LINES

    with np.errstate(over="ignore"):  # floats past half's range become infinities, as OpenEXR makes them
        block = np.ascontiguousarray(pixels[first : first + LINES], dtype="<f2" if dtype == "half" else "<f4")
    lines, width, channels = block.shape
    src = block.view(np.uint8).reshape(lines, width, channels, block.itemsize)
    out = np.empty(src.size, np.uint8)
    if block.size >= _COMPILED_QUANTIZE // 16 and "toonbake.kernels" in sys.modules:
        from toonbake.kernels import exr_zip_chunk

        exr_zip_chunk(block.view("<u2").reshape(lines, width, channels, -1), order, out)
        return out
    raw = src[:, :, order].transpose(0, 2, 1, 3).reshape(-1)
    split = np.concatenate((raw[0::2], raw[1::2]))
    out[0] = split[0]
    out[1:] = split[1:] - split[:-1] + np.uint8(128)  # uint8: modulo 256
    return out


def _write_exr(path: str, pixels: np.ndarray, dtype: str, colorspace: str, attributes) -> None:
    """:func:`write_image` for EXR by :mod:`toonbake.exrfile` (ZIP, ISA-L
    level :data:`EXR_LEVEL`), chunk by chunk (no whole-map copy unless
    NaN or infinities are replaced, as :func:`quantize` does)."""
    from toonbake import exrfile

    height, width, channels = pixels.shape
    names = _EXR_NAMES[channels]
    text = {key: str(value) for key, value in (attributes or {}).items()}
    text["colorInteropID"] = COLORSPACES[colorspace]  # what OpenImageIO writes for oiio:ColorSpace
    exrfile.check(names, dtype, text, EXR_LEVEL)  # before the file is opened: nothing half-written
    pixels = quantize(pixels, dtype)
    order = exrfile.channel_order(names)
    try:
        with open(path, "wb") as fh:
            exrfile.write_exr(
                fh,
                width,
                height,
                names,
                dtype,
                lambda y: exr_chunk(pixels, y, order, dtype),
                attributes=text,
                level=EXR_LEVEL,
            )
    except OSError as e:
        raise ImageError(f"{path}: cannot write image ({e.strerror or e})") from None


def write_images(jobs, *, threads: int | None = None, done=None) -> None:
    """Write several images at once: ``jobs`` is a sequence of ``(path,
    pixels, options)``, ``options`` the keyword arguments of
    :func:`write_image`. OpenImageIO and ISA-L release the GIL while they
    compress, so an EXR and a PNG of one map are written in the time of the
    slower one. Each file is exactly what :func:`write_image` writes
    (compression is deterministic); the first error (in ``jobs`` order) is
    raised after every write has finished. ``done(n, total)``, if given, is
    called (in the thread that called this) as the n-th image is finished,
    for progress.
    """
    from concurrent.futures import ThreadPoolExecutor, as_completed

    jobs = list(jobs)
    report = done or (lambda n, total: None)
    if len(jobs) < 2 or threads == 1:
        for n, (path, pixels, options) in enumerate(jobs, 1):
            write_image(path, pixels, **options)
            report(n, len(jobs))
        return
    with ThreadPoolExecutor(max_workers=min(len(jobs), threads or os.cpu_count() or 1)) as pool:
        futures = [pool.submit(write_image, path, pixels, **options) for path, pixels, options in jobs]
        for n, _ in enumerate(as_completed(futures), 1):
            report(n, len(jobs))
    for f in futures:
        f.result()


def linear_to_srgb(x: np.ndarray) -> np.ndarray:
    """The sRGB transfer function (IEC 61966-2-1), float32 in, float32 out."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1 / 2.4) - 0.055).astype(np.float32)


def srgb_to_linear(x: np.ndarray) -> np.ndarray:
    """Inverse of :func:`linear_to_srgb`."""
    x = np.clip(np.asarray(x, dtype=np.float32), 0.0, 1.0)
    return np.where(x <= 0.04045, x / 12.92, np.power((x + 0.055) / 1.055, 2.4)).astype(np.float32)


# --- Shaded images and the maps shading reads: the policy at the edge -------
# What toonbake shade, sweep and preview write (bit depth by extension, sRGB
# PNG or linear EXR) and how they read a normal map and its extra maps (the
# colour space of an albedo, the size rules of toonbake.textures, errors that
# name the file). toonbake.shade itself is pure arrays.

#: Bit depths a shaded image can be stored with, by extension; the first is the default.
SHADED_FORMATS = {".png": (8, 16), ".exr": (16, 32)}

_SHADED_DTYPES = {(".png", 8): "uint8", (".png", 16): "uint16", (".exr", 16): "half", (".exr", 32): "float"}


def shaded_bits(path: str | os.PathLike, bits: int | None, *, param: str = "path") -> int:
    """The bit depth a shaded image is stored with at ``path``.

    Parameters
    ----------
    path : str or os.PathLike
        The output file; its extension (``.png`` or ``.exr``) decides.
    bits : int or None
        8 or 16 for PNG, 16 (half) or 32 (float) for EXR; None: the
        default, 8 for PNG, 16 for EXR.
    option : str
        What OptionError names for a bad extension.

    Returns
    -------
    int
        The bit depth.

    Examples
    --------
    >>> from toonbake.imageio import shaded_bits
    >>> shaded_bits("rock.toon.png", None), shaded_bits("rock.toon.exr", 32)
    (8, 32)
    """
    ext = os.path.splitext(os.fspath(path))[1].lower()
    if ext not in SHADED_FORMATS:
        raise OptionError(param, f"{os.fspath(path)}: unknown output extension {ext or '(none)'!r}; use .png or .exr")
    allowed = SHADED_FORMATS[ext]
    if bits is None:
        return allowed[0]
    if bits not in allowed:
        raise OptionError("bits", f"{ext} output holds {' or '.join(map(str, allowed))} bits, not {bits}")
    return bits


def for_storage(rgba: np.ndarray, path: str | os.PathLike) -> tuple[np.ndarray, str]:
    """Shaded pixels as they are stored at ``path``: (pixels, colorspace).
    PNG keeps the display values (tagged sRGB); EXR is linear."""
    if os.path.splitext(os.fspath(path))[1].lower() == ".exr":
        out = rgba.copy()
        out[:, :, :3] = srgb_to_linear(rgba[:, :, :3])
        return out, "linear"
    return rgba, "srgb"


def write_shaded(path: str | os.PathLike, rgba: np.ndarray, *, bits: int | None = None) -> None:
    """Write a shaded image (what :func:`toonbake.shade` returns).

    A PNG stores the display values as they are, tagged sRGB; an EXR stores
    them converted to linear (:func:`for_storage`). Alpha is straight. The
    file is written in place: the commands write to an
    :class:`~toonbake.outputs.OutputSet` temporary, which keeps the final
    file until the write succeeded.

    Parameters
    ----------
    path : str or os.PathLike
        ``.png`` or ``.exr``.
    rgba : (H, W, 4) float32
        Display (sRGB-encoded) RGB in [0, 1] and alpha.
    bits : int or None
        See :func:`shaded_bits` (default: 8 for PNG, 16 for EXR).

    Returns
    -------
    None
        ImageError naming the file when it cannot be written.

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> from toonbake.imageio import read_image, write_shaded
    >>> path = os.path.join(tempfile.mkdtemp(), "grey.png")
    >>> write_shaded(path, np.full((2, 3, 4), 0.5, np.float32))
    >>> image = read_image(path)
    >>> image.pixels.shape, image.bits, round(float(image.pixels[0, 0, 0]) * 255)
    ((2, 3, 4), 8, 128)
    """
    path = os.fspath(path)
    bits = shaded_bits(path, bits)
    ext = os.path.splitext(path)[1].lower()
    pixels, colorspace = for_storage(rgba, path)
    write_image(path, pixels, dtype=_SHADED_DTYPES[(ext, bits)], colorspace=colorspace)


def read_normal_map(path: str | os.PathLike) -> tuple[np.ndarray, dict]:
    """Read a normal map file (as ``bake`` or ``billboard`` write them).

    Parameters
    ----------
    path : str or os.PathLike
        PNG (8 or 16 bits) or EXR, RGB or RGBA.

    Returns
    -------
    pixels : (H, W, C) float32
        The stored values, ``RGB = (N + 1) / 2`` (:mod:`toonbake.conventions`).
    attributes : dict
        The header attributes (``toonbake:kind``, ``toonbake:seam_rings``).

    Raises InputError naming the file unless it is an RGB(A) image.

    Examples
    --------
    >>> import os, tempfile, numpy as np
    >>> from toonbake.imageio import read_normal_map, write_image
    >>> path = os.path.join(tempfile.mkdtemp(), "flat.normals.png")
    >>> write_image(path, np.tile(np.float32([0.5, 0.5, 1.0, 1.0]), (4, 4, 1)), dtype="uint16")
    >>> pixels, attributes = read_normal_map(path)
    >>> pixels.shape, pixels[0, 0].tolist()
    ((4, 4, 4), [0.5000076293945312, 0.5000076293945312, 1.0, 1.0])
    """
    path = os.fspath(path)
    image = read_image(path)
    return check_normal_map(image.pixels, source=path), image.attributes


def read_plane(path: str | os.PathLike, shape: tuple[int, int] | None = None, *, what: str = "map") -> np.ndarray:
    """Read channel 0 of an image file (a curvature map, a line mask):
    ``(H, W)`` float32. With ``shape`` (H, W), InputError naming the file
    unless the image has that size."""
    path = os.fspath(path)
    values = read_image(path).pixels[:, :, 0]
    if shape is not None:
        try:
            plane(values, shape, what)
        except InputError as exc:
            raise InputError(f"{path}: {exc}") from None
    return values


def read_albedo(path: str | os.PathLike, shape: tuple[int, int] | None) -> np.ndarray:
    """Read an albedo map for a normal map of ``shape`` (H, W): ``(H, W, 3)``
    float32 display (sRGB-encoded) values (an image tagged linear, as the
    bake's ``NAME.albedo.exr``, is encoded first);
    :func:`toonbake.textures.texel_map`'s size rule; InputError naming the
    file."""
    path = os.fspath(path)
    image = read_image(path)
    pixels = image.pixels
    space = str(image.attributes.get("oiio:ColorSpace", "")).lower()
    if "lin" in space or (not space and os.path.splitext(path)[1].lower() == ".exr"):
        pixels = pixels.copy()
        pixels[:, :, :3] = linear_to_srgb(np.clip(pixels[:, :, :3], 0.0, None))
    try:
        return texel_map(pixels, shape or pixels.shape[:2], what="albedo map")
    except InputError as exc:
        raise InputError(f"{path}: {exc}") from None


def read_occlusion(path: str | os.PathLike, shape: tuple[int, int] | None) -> np.ndarray:
    """Read an occlusion map (the bake's ``ao``, channel 0) for a normal map
    of ``shape`` (H, W): ``(H, W)`` float32;
    :func:`toonbake.textures.texel_map`'s size rule; InputError naming the
    file."""
    path = os.fspath(path)
    try:
        pixels = read_image(path).pixels[:, :, :1]
        return texel_map(pixels, shape or pixels.shape[:2], what="occlusion map", channels=1)[:, :, 0]
    except InputError as exc:
        if str(exc).startswith(path):
            raise
        raise InputError(f"{path}: {exc}") from None
