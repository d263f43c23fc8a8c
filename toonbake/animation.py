"""Previews of a light sweep: contact sheet, APNG and GIF; labelled sheets.

Frames arrive as float32 ``(H, W, 4)`` display RGB with straight alpha
(:func:`toonbake.shade.shade_prepared`). Pillow writes the animations and is
imported here only (OpenImageIO, which writes every other image, has no
animated PNG or GIF writer). All of it is deterministic: no timestamps, a
fixed palette method, no dithering.
"""

from __future__ import annotations

import math

import numpy as np

from toonbake.errors import OptionError


def preview_factor(shape: tuple[int, int], size: int) -> int:
    """The integer box-filter factor that brings a frame's longest side to at
    most ``size`` texels (``size`` 0: full size)."""
    if size < 0:
        raise OptionError("preview_size", f"must be 0 (full size) or a number of texels, not {size}")
    if size == 0:
        return 1
    return max(1, math.ceil(max(shape) / size))


def downsample(rgba: np.ndarray, factor: int) -> np.ndarray:
    """Box-filter ``(H, W, 4)`` straight-alpha pixels by an integer factor,
    averaging colour weighted by alpha (so transparent texels do not bleed
    into the silhouette). The border is padded by repeating the last
    row/column. Returns ``(ceil(H/f), ceil(W/f), 4)`` float32."""
    rgba = np.asarray(rgba, dtype=np.float32)
    if factor == 1:
        return rgba
    h, w = rgba.shape[:2]
    hp, wp = -(-h // factor) * factor, -(-w // factor) * factor
    if (hp, wp) != (h, w):
        rgba = np.pad(rgba, ((0, hp - h), (0, wp - w), (0, 0)), mode="edge")
    # Premultiply all four channels at once (channel 3 becomes alpha^2 and is
    # replaced below): a strided multiply of three channels is twice as slow.
    blocks = _block_sums(rgba * rgba[:, :, 3:], factor)
    blocks[:, :, 3] = _block_sums(rgba[:, :, 3], factor)
    blocks *= np.float32(1.0 / (factor * factor))
    alpha = blocks[:, :, 3:]
    np.divide(blocks[:, :, :3], alpha, out=blocks[:, :, :3], where=alpha > 0)
    blocks[:, :, :3][np.broadcast_to(alpha == 0, blocks[:, :, :3].shape)] = 0.0
    return blocks


def _block_sums(a: np.ndarray, factor: int) -> np.ndarray:
    """Sums over ``factor x factor`` blocks of the first two axes: rows of
    each block, then its columns, as strided slices (each texel read once;
    a reshaped sum over two axes is several times slower)."""
    rows = a[0::factor].copy()
    for i in range(1, factor):
        rows += a[i::factor]
    blocks = rows[:, 0::factor].copy()
    for j in range(1, factor):
        blocks += rows[:, j::factor]
    return blocks


def sheet_layout(count: int, columns: int | None) -> tuple[int, int]:
    """(columns, rows) of a contact sheet of ``count`` frames; ``columns``
    None: the smallest square-ish grid."""
    if columns is None:
        columns = math.ceil(math.sqrt(count))
    if columns < 1:
        raise OptionError("columns", f"must be 1 or more, not {columns}")
    columns = min(columns, count)
    return columns, math.ceil(count / columns)


def contact_sheet(frames: list[np.ndarray], columns: int | None = None) -> np.ndarray:
    """All frames in one grid, left to right then top to bottom; empty cells
    are transparent. ``(rows H, columns W, 4)`` float32."""
    cols, rows = sheet_layout(len(frames), columns)
    h, w, c = frames[0].shape
    sheet = np.zeros((rows * h, cols * w, c), dtype=np.float32)
    for k, frame in enumerate(frames):
        r, q = divmod(k, cols)
        sheet[r * h : (r + 1) * h, q * w : (q + 1) * w] = frame
    return sheet


#: Height in pixels of a labelled sheet's strip (Pillow's default bitmap
#: font is 11 pixels high).
LABEL_HEIGHT = 15


def _label_font():
    """Pillow's built-in bitmap font: no font file, same pixels everywhere
    (``load_default`` returns a FreeType font on Pillow >= 10.1)."""
    from PIL import ImageFont

    load = getattr(ImageFont, "load_default_imagefont", None)
    return load() if load is not None else ImageFont.load_default()


def label_strip(text: str, width: int, *, height: int = LABEL_HEIGHT, color=(1.0, 1.0, 1.0)) -> np.ndarray:
    """An opaque ``(height, width, 4)`` float32 strip of ``color`` with
    ``text`` in black (white on a dark ``color``), left-aligned, cut with
    "..." where it does not fit."""
    from PIL import Image, ImageDraw

    font = _label_font()
    color = np.clip(np.asarray(color, dtype=np.float32).reshape(3), 0.0, 1.0)
    ink = 0 if float(color @ np.array([0.2126, 0.7152, 0.0722], np.float32)) >= 0.5 else 255
    room = max(0, width - 6)
    text = str(text)
    if font.getlength(text) > room:
        while text and font.getlength(text + "...") > room:
            text = text[:-1]
        text = text + "..." if text else ""
    mask = Image.new("L", (width, height), 0)
    top = max(0, (height - 11) // 2)
    ImageDraw.Draw(mask).text((3, top), text, fill=255, font=font)
    coverage = np.asarray(mask, dtype=np.float32)[:, :, None] / 255.0
    strip = np.empty((height, width, 4), np.float32)
    strip[:, :, :3] = color * (1.0 - coverage) + np.float32(ink / 255.0) * coverage
    strip[:, :, 3] = 1.0
    return strip


def labelled_sheet(
    frames: list[np.ndarray], labels: list[str], columns: int | None = None, *, color=(1.0, 1.0, 1.0)
) -> np.ndarray:
    """A contact sheet whose cells carry a label strip above each frame:
    cells of ``(H + LABEL_HEIGHT) x W``, laid out as :func:`contact_sheet`.
    Frames all have one shape ``(H, W, 4)``."""
    if len(labels) != len(frames):
        raise ValueError("one label per frame")
    shapes = {f.shape for f in frames}
    if len(shapes) != 1:
        raise ValueError(f"frames of different shapes: {sorted(shapes)}")
    width = frames[0].shape[1]
    cells = [
        np.concatenate([label_strip(t, width, color=color), np.asarray(f, np.float32)], axis=0)
        for f, t in zip(frames, labels)
    ]
    return contact_sheet(cells, columns)


def _bytes(rgba: np.ndarray) -> np.ndarray:
    return np.rint(np.clip(np.nan_to_num(rgba, nan=0.0), 0.0, 1.0) * 255.0).astype(np.uint8)


def _duration_ms(fps: float) -> int:
    if not (fps > 0 and math.isfinite(fps)):
        raise OptionError("fps", f"must be a positive number, not {fps}")
    return max(1, round(1000.0 / fps))


def write_apng(path: str, frames: list[np.ndarray], *, fps: float) -> None:
    """A looping animated PNG (8-bit RGBA, straight alpha); each frame
    replaces the last (blend 'source', no disposal)."""
    from PIL import Image

    images = [Image.fromarray(_bytes(f), "RGBA") for f in frames]
    images[0].save(
        path,
        format="PNG",
        save_all=True,
        append_images=images[1:],
        duration=_duration_ms(fps),
        loop=0,
        disposal=0,
        blend=0,
    )


def _palette(data: list[np.ndarray], colors: int) -> np.ndarray:
    """Up to ``colors`` RGB entries (median cut over the opaque texels of
    every frame) as ``(k, 3)`` uint8."""
    from PIL import Image

    opaque = np.concatenate([d[:, :, :3][d[:, :, 3] >= 128] for d in data])
    if len(opaque) == 0:
        return np.zeros((1, 3), np.uint8)
    quantized = Image.fromarray(opaque[None], "RGB").quantize(
        colors=colors, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE
    )
    entries = np.array(quantized.getpalette(), dtype=np.uint8).reshape(-1, 3)
    return entries[np.unique(np.asarray(quantized))]


def _nearest_index(rgb: np.ndarray, palette: np.ndarray) -> np.ndarray:
    """Each texel's nearest palette entry, by squared RGB distance, computed
    once per distinct colour (toon frames have few)."""
    codes = (rgb[:, :, 0].astype(np.uint32) << 16) | (rgb[:, :, 1].astype(np.uint32) << 8) | rgb[:, :, 2]
    distinct, inverse = np.unique(codes.reshape(-1), return_inverse=True)
    colours = np.stack([(distinct >> 16) & 255, (distinct >> 8) & 255, distinct & 255], axis=1).astype(np.int32)
    nearest = np.empty(len(distinct), dtype=np.uint8)
    for start in range(0, len(distinct), 4096):
        diff = colours[start : start + 4096, None, :] - palette[None, :, :].astype(np.int32)
        nearest[start : start + 4096] = np.argmin(np.einsum("ukc,ukc->uk", diff, diff), axis=1)
    return nearest[inverse].reshape(rgb.shape[:2])


def write_gif(path: str, frames: list[np.ndarray], *, fps: float) -> None:
    """A looping GIF: one palette of up to 255 colours for every frame
    (median cut over all frames, no dithering: flat toon bands stay flat and
    do not flicker), index 255 transparent where alpha < 0.5."""
    from PIL import Image

    data = [_bytes(f) for f in frames]
    palette = _palette(data, 255)
    entries = np.zeros((256, 3), np.uint8)
    entries[: len(palette)] = palette
    images = []
    for d in data:
        index = _nearest_index(d[:, :, :3], palette)
        index[d[:, :, 3] < 128] = 255
        image = Image.fromarray(index, "P")
        image.putpalette(entries.reshape(-1).tolist())
        images.append(image)
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=_duration_ms(fps),
        loop=0,
        disposal=2,
        transparency=255,
        optimize=False,
    )


def write_previews(
    frames: list[np.ndarray],
    *,
    sheet: str | None = None,
    columns: int | None = None,
    sheet_bits: int = 8,
    apng: str | None = None,
    gif: str | None = None,
    fps: float = 12.0,
) -> None:
    """Write whichever of the contact sheet (PNG), APNG and GIF are asked
    for, concurrently (their encoders release the GIL)."""
    from concurrent.futures import ThreadPoolExecutor

    from toonbake.imageio import write_shaded

    jobs = []
    if sheet:
        jobs.append(lambda: write_shaded(sheet, contact_sheet(frames, columns), bits=sheet_bits))
    if apng:
        jobs.append(lambda: write_apng(apng, frames, fps=fps))
    if gif:
        jobs.append(lambda: write_gif(gif, frames, fps=fps))
    with ThreadPoolExecutor(max_workers=max(1, len(jobs))) as pool:
        for future in [pool.submit(job) for job in jobs]:
            future.result()
