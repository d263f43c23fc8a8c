"""Image files through OpenImageIO: the only module that imports it.

OpenImageIO does not raise: ``create`` returns None, ``open``/``write_image``
return False and the reason waits in ``geterror()``. Those become
:class:`~toonbake.errors.ImageError` here. Two more quirks are handled here:

* PNG alpha is *associated* by default (pixels are premultiplied on read and
  un-premultiplied on write), which destroys the RGB of alpha-0 gutter texels
  of a normal map. Every read and write sets ``oiio:UnassociatedAlpha``.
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

from toonbake.errors import ImageError

#: Pixel types by name, for :func:`write_image`.
PIXEL_TYPES = {
    "uint8": oiio.UINT8,
    "uint16": oiio.UINT16,
    "half": oiio.HALF,
    "float": oiio.FLOAT,
}
_MAXVAL = {"uint8": 255.0, "uint16": 65535.0}

#: EXR codec: lossless ZIP (16-scanline blocks) at zlib level 1: on a
#: 2048^2 float normal map (bench/bench_io.py, a shared machine) as fast as
#: the default level or faster in every run (17% in the median of four
#: alternating runs), its file 1% smaller; zips, piz and rle are slower or
#: larger (half floats are ``dtype="half"``).
EXR_COMPRESSION = "zip:1"
#: PNG zlib level, with the "up" filter (bench/bench_io.py).
PNG_LEVEL = 1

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


def _config() -> "oiio.ImageSpec":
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
    """Read an image file; raise ImageError naming the file if it cannot."""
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
        raise ImageError(f"{path}: cannot read image ({reason[0] if printed else reason[-1] if reason else 'unknown format'})")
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
            f"{os.fspath(path)}: unknown image extension {ext or '(none)'!r}; "
            f"use one of {', '.join(sorted(FORMATS))}"
        ) from None


def quantize(pixels: np.ndarray, dtype: str) -> np.ndarray:
    """float [0, 1] to the stored integer type (round to nearest), or float
    types unchanged. NaN becomes 0."""
    pixels = np.nan_to_num(np.asarray(pixels, dtype=np.float32), nan=0.0)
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
    ``compression``: the EXR codec (``"zip"``, ``"zips"``, ``"piz"``, ...,
    optionally ``"zip:LEVEL"``) or the PNG zlib level (``"1"`` to ``"9"``);
    None for :data:`EXR_COMPRESSION` / :data:`PNG_LEVEL`."""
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
        # libpng's adaptive filtering at zlib level 6 spends ~3 s on a 2048^2
        # 16-bit map; the "up" filter at level 1 takes ~0.8 s and, on smooth
        # maps, compresses as well or better. Level 1 kept (bench/bench_io.py
        # on a shared machine): levels 2-4 were within run-to-run noise of it
        # at 2048^2 (4: 14% smaller) but up to 2.3x slower at 4096^2; 5 and
        # up take 2-15x as long for at most 18% smaller files.
        spec.attribute("png:filter", 32)
        spec.attribute("png:compressionLevel", int(compression or PNG_LEVEL))
    for key, value in sorted((attributes or {}).items()):
        spec.attribute(key, str(value))
    out = oiio.ImageOutput.create(fmt)
    if out is None:
        raise ImageError(f"{path}: cannot create a {fmt} writer ({oiio.geterror()})")
    data = np.ascontiguousarray(quantize(pixels, dtype))
    try:
        if not out.open(path, spec):
            raise ImageError(f"{path}: cannot open for writing ({out.geterror()})")
        if not out.write_image(data):
            raise ImageError(f"{path}: cannot write image ({out.geterror()})")
    finally:
        closed = out.close()
    if not closed:
        raise ImageError(f"{path}: cannot finish writing ({out.geterror()})")


def write_images(jobs, *, threads: int | None = None) -> None:
    """Write several images at once: ``jobs`` is a sequence of ``(path,
    pixels, options)``, ``options`` the keyword arguments of
    :func:`write_image`. OpenImageIO releases the GIL while it compresses,
    so an EXR and a PNG of one map are written in the time of the slower
    one. Each file is exactly what :func:`write_image` writes (compression
    is deterministic); the first error (in ``jobs`` order) is raised after
    every write has finished.
    """
    from concurrent.futures import ThreadPoolExecutor

    jobs = list(jobs)
    if len(jobs) < 2 or threads == 1:
        for path, pixels, options in jobs:
            write_image(path, pixels, **options)
        return
    with ThreadPoolExecutor(max_workers=min(len(jobs), threads or os.cpu_count() or 1)) as pool:
        futures = [pool.submit(write_image, path, pixels, **options) for path, pixels, options in jobs]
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
