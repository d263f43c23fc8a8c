"""Texture maps laid over a normal map's texels: pure array checks and fitting.

A normal map is ``(H, W, C)`` with C of 3 or 4 (:func:`check_normal_map`).
The maps that go with it (a curvature map, a line mask, an albedo or an
occlusion map) are used texel for texel at its size (:func:`plane`) or, for
the toon controls' albedo and occlusion, another size of the same aspect
ratio is sampled bilinearly at the normal map's texel centres
(:func:`texel_map`; :mod:`toonbake.conventions`, "Images").

Both :mod:`toonbake.shade` (arrays a caller passes) and
:mod:`toonbake.imageio` (the same maps read from files, whose errors name the
file) check maps here, so the rules and their messages are written once.
"""

from __future__ import annotations

import numpy as np

from toonbake.errors import InputError


def check_normal_map(pixels: np.ndarray, *, source: str = "normal map") -> np.ndarray:
    """``pixels`` as float32 ``(H, W, C)``, or InputError naming ``source``
    unless it has RGB or RGBA channels."""
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim != 3 or pixels.shape[2] < 3:
        channels = pixels.shape[2] if pixels.ndim == 3 else 1
        raise InputError(f"{source}: a normal map needs RGB or RGBA channels, not {channels}")
    return pixels


def plane(image: np.ndarray, shape: tuple[int, int], what: str) -> np.ndarray:
    """Channel 0 of an ``(H, W[, C])`` image as float32 ``(H, W)``;
    InputError naming ``what`` unless it is ``shape``."""
    values = np.asarray(image, dtype=np.float32)
    if values.ndim == 3:
        values = values[:, :, 0]
    if values.shape != tuple(shape):
        size = f"{values.shape[1]} x {values.shape[0]}" if values.ndim == 2 else f"of shape {values.shape}"
        raise InputError(f"{what} is {size}, the normal map {shape[1]} x {shape[0]}")
    return values


def texel_map(image: np.ndarray, shape: tuple[int, int], *, what: str = "map", channels: int = 3) -> np.ndarray:
    """An albedo or occlusion image for a normal map of ``shape`` (H, W):
    ``(H, W, channels)`` float32 (a 1-channel image is repeated).

    The normal map's size: as is. Another size of the same aspect ratio
    (within 1 %): sampled bilinearly at the normal map's texel centres (an
    image row order shared by both, edges clamped). InputError naming
    ``what`` for another aspect ratio or too few channels."""
    image = np.asarray(image, dtype=np.float32)
    if image.ndim == 2:
        image = image[:, :, None]
    if image.ndim != 3 or image.shape[0] < 1 or image.shape[1] < 1:
        raise InputError(f"{what}: not an image")
    if image.shape[2] < channels:
        if image.shape[2] != 1:
            raise InputError(f"{what}: needs {channels} channels, not {image.shape[2]}")
        image = np.repeat(image, channels, axis=2)
    image = image[:, :, :channels]
    h, w = image.shape[:2]
    height, width = shape
    if (h, w) == (height, width):
        return np.ascontiguousarray(image)
    if abs(w / h - width / height) > 0.01 * (width / height):
        raise InputError(f"{what} is {w} x {h}, the normal map {width} x {height}: not the same aspect ratio")

    def axis(n_out: int, n_in: int):
        x = np.clip((np.arange(n_out) + 0.5) * (n_in / n_out) - 0.5, 0.0, n_in - 1)
        i0 = np.minimum(x.astype(np.intp), n_in - 1)
        return i0, np.minimum(i0 + 1, n_in - 1), (x - i0).astype(np.float32)

    y0, y1, fy = axis(height, h)
    x0, x1, fx = axis(width, w)
    rows = image[y0] * (1 - fy)[:, None, None] + image[y1] * fy[:, None, None]
    return (rows[:, x0] * (1 - fx)[None, :, None] + rows[:, x1] * fx[None, :, None]).astype(np.float32)
