"""Conventions every stage shares, written once.

Images
    Arrays are ``(H, W, C)``, row 0 is the **top** row. Texel (column ``i``,
    row ``j``) of a ``W x H`` image has its centre at
    ``u = (i + 0.5) / W``, ``v = 1 - (j + 0.5) / H`` (OBJ convention: ``v``
    points up). In continuous *pixel coordinates* ``(x, y)`` texel ``(i, j)``
    covers ``[i, i+1] x [j, j+1]``, so ``x = u W`` and ``y = (1 - v) H``.
    glTF's ``v`` points down: flip on glTF import/export only.

Normals
    Object-space normals are stored ``RGB = (N + 1) / 2`` in exactly the mesh
    file's axes (no swizzle, no handedness flip), as linear data (never sRGB).
    A zero vector (no normal) encodes as 0.5 grey; decoding it gives zero.

dtypes
    Geometry is float64; texel buffers are float32. Quantisation to
    uint8/uint16 happens only in :mod:`toonbake.imageio`.
"""

from __future__ import annotations

import numpy as np


def uv_to_pixel(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """``(..., 2)`` UVs to continuous pixel coordinates ``(..., 2)`` (x, y)."""
    uv = np.asarray(uv, dtype=np.float64)
    return np.stack([uv[..., 0] * width, (1.0 - uv[..., 1]) * height], axis=-1)


def pixel_to_uv(xy: np.ndarray, width: int, height: int) -> np.ndarray:
    """Inverse of :func:`uv_to_pixel`."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.stack([xy[..., 0] / width, 1.0 - xy[..., 1] / height], axis=-1)


def texel_centers_uv(width: int, height: int) -> np.ndarray:
    """``(H, W, 2)`` float64: the UV of every texel centre."""
    i = (np.arange(width) + 0.5) / width
    v = 1.0 - (np.arange(height) + 0.5) / height
    return np.stack(np.broadcast_arrays(i[None, :], v[:, None]), axis=-1)


def encode_normals(normals: np.ndarray) -> np.ndarray:
    """Unit normals ``(..., 3)`` to encoded values in [0, 1], float32."""
    return ((np.asarray(normals, dtype=np.float64) + 1.0) * 0.5).astype(np.float32)


def decode_normals(rgb: np.ndarray) -> np.ndarray:
    """Encoded ``(..., 3)`` values to unit normals, float32.

    Texels that are no normal decode to the zero vector, never NaN: non-finite
    ones, and those shorter than 0.5 before normalising (a real unit normal
    survives 8-bit quantisation with length > 0.99, while the "no normal"
    grey 0.5 comes back from 8/16-bit files as 128/255 or 32768/65535, a
    tiny but non-zero vector).
    """
    n = np.asarray(rgb, dtype=np.float32) * 2.0 - 1.0
    n = np.where(np.isfinite(n), n, 0.0)
    length = np.sqrt(np.sum(n * n, axis=-1, keepdims=True))
    ok = length > 0.5
    return np.where(ok, n / np.where(ok, length, 1.0), 0.0).astype(np.float32)


def normalize(v: np.ndarray, axis: int = -1) -> np.ndarray:
    """Unit vectors along ``axis``; zero vectors stay zero (no NaN)."""
    v = np.asarray(v)
    length = np.sqrt(np.sum(v * v, axis=axis, keepdims=True))
    return np.where(length > 0, v / np.where(length > 0, length, 1), 0)


# Lines on an atlas at any map size (../docs/method.md, "On an atlas and at
# any map size"). The bake and the shading stages both read these, so they
# are written here once.

#: Normal-map header attribute: how many rings of gutter texels around each
#: chart hold the surface's continuation across the chart's border (the
#: seam-aware gutter). Absent or 0: the gutter is plain nearest-texel padding.
SEAM_RINGS_ATTRIBUTE = "toonbake:seam_rings"

#: The map size at which the edge stencil's step is one texel (the paper's
#: equation literally at this size or smaller).
EDGE_STEP_REFERENCE = 1024


def auto_edge_step(width: int, height: int) -> float:
    """The ``auto`` edge step of eq. 1 on a ``width x height`` map, in
    texels: ``max(1, N / 1024)`` with ``N`` the larger side, so the stencil
    spans the same fraction of the map (and of the surface) at every size."""
    return max(1.0, max(int(width), int(height)) / EDGE_STEP_REFERENCE)


def seam_rings(size: int) -> int:
    """Rings of seam-aware gutter a ``size``-square bake writes by default:
    enough for the ``auto`` step's taps (``ceil(step)``) and at least two,
    so a one-texel step still reads true values with one ring to spare for
    bilinear filtering."""
    return max(2, int(np.ceil(auto_edge_step(size, size))))


def ring_owners(labels: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Which chart each seam-ring texel belongs to: ``labels`` ``(H, W)``
    int (a chart's label on its texels, 0 elsewhere) with every ``ring``
    ``(H, W)`` bool texel given the label of a chart nearest it in the
    Chebyshev distance that measures the ring (ties: the larger label),
    grown one ring per pass so the work is in the gutters alone. Ring
    texels no chart reaches keep 0. Returns a new array."""
    padded = np.pad(labels, 1)
    i, j = np.nonzero(ring)
    i, j = i + 1, j + 1
    while len(i):
        grown = padded[i - 1, j - 1].copy()
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                np.maximum(grown, padded[i + dy, j + dx], out=grown)
        take = grown > 0
        if not take.any():
            break
        padded[i[take], j[take]] = grown[take]
        i, j = i[~take], j[~take]
    return padded[1:-1, 1:-1]
