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

Up axes
    ``--up`` (billboard, preview, sweep, view, export) names the mesh's up
    axis U, one of :data:`UP_AXES`; ``y`` and ``z`` mean ``+y`` and ``+z``
    (and are how both are recorded, so ``--up +y`` and ``--up y`` write the
    same bytes). Each axis has a right-handed *up frame* (R, U, F), right,
    up and front (F = R x U), that the views, the sweep formula, the default
    camera and the default light are written in: "the front" is F, "right"
    is R. The frame is the y-up frame (x, y, z) turned by the shortest
    rotation taking +y to U (for -y, half a turn about x, so image right
    stays +x as for every up axis but +-x):

    ======  ======  ======  ======
    up      R       U       F
    ======  ======  ======  ======
    +x      -y      +x      +z
    -x      +y      -x      +z
    +y      +x      +y      +z
    -y      +x      -y      -z
    +z      +x      +z      -y
    -z      +x      -z      +y
    ======  ======  ======  ======

    +y is the usual y-up frame (front +z), +z Blender's (front -y, seen in
    its front view). A vector written in y-up terms, such as the default
    light ``(0.3, 0.6, 1)`` (right, up, front), is ``x R + y U + z F`` for
    another up axis (:func:`from_up_frame`), so an asset lying along -x is
    lit from its "above" as a y-up one is.
"""

from __future__ import annotations

import sys

import numpy as np

#: A texel or pixel with no normal: the encoded zero vector (0.5 grey) with
#: alpha 0. A billboard's background, which ``shade`` recognises as such.
NO_NORMAL = (0.5, 0.5, 0.5, 0.0)

#: The up axes ``--up`` takes; ``y`` and ``z`` are also accepted, for +y and +z.
UP_AXES = ("+x", "-x", "+y", "-y", "+z", "-z")

# (right, up, front) of each up axis as (axis index, sign) pairs: the
# frames are signed permutations, so a vector in an up frame is built by
# placing and negating its components, with no arithmetic that could change
# a bit of the y-up and z-up results. Keys are the recorded spellings.
_UP_FRAMES = {
    "+x": ((1, -1.0), (0, 1.0), (2, 1.0)),
    "-x": ((1, 1.0), (0, -1.0), (2, 1.0)),
    "y": ((0, 1.0), (1, 1.0), (2, 1.0)),
    "-y": ((0, 1.0), (1, -1.0), (2, -1.0)),
    "z": ((0, 1.0), (2, 1.0), (1, -1.0)),
    "-z": ((0, 1.0), (2, -1.0), (1, 1.0)),
}
_UP_SPELLINGS = {"+x": "+x", "-x": "-x", "y": "y", "+y": "y", "-y": "-y", "z": "z", "+z": "z", "-z": "-z"}


def up_axis(up: str, *, param: str = "up") -> str:
    """The recorded spelling of an up axis (``+y`` -> ``y``, ``+z`` -> ``z``,
    the others as given); OptionError naming ``param`` for anything else."""
    key = up.strip() if isinstance(up, str) else up
    if key not in _UP_SPELLINGS:
        from toonbake.errors import OptionError

        raise OptionError(param, f"{up!r} is not one of {', '.join(UP_AXES)} (y and z mean +y and +z)")
    return _UP_SPELLINGS[key]


def up_frame(up: str = "y") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R, U, F): the right, up and front unit axes (3,) float64 of an up
    axis (module notes, "Up axes")."""
    frame = []
    for index, sign in _UP_FRAMES[up_axis(up)]:
        axis = np.zeros(3)
        axis[index] = sign
        frame.append(axis)
    return tuple(frame)


def from_up_frame(vector, up: str = "y") -> tuple[float, float, float]:
    """``(x, y, z)`` given in y-up terms (x right, y up, z front) as world
    axes for the up axis ``up``: ``x R + y U + z F``, each component placed
    and signed exactly (the identity for y)."""
    out = [0.0, 0.0, 0.0]
    for value, (index, sign) in zip(vector, _UP_FRAMES[up_axis(up)]):
        out[index] = float(value) if sign > 0 else -float(value)
    return tuple(out)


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
    ``(H, W)`` bool texel given the label of the chart nearest it in the
    Chebyshev distance that measures the ring, grown one ring per pass so
    the work is in the gutters alone. A texel as near to two charts as to
    one (the middle of an odd gutter) belongs to neither, whatever the
    labels' numbering (the bake's and shade's differ): it keeps 0, as do
    ring texels no chart reaches. Returns a new array.

    Where numba is loaded anyway (the bake), a compiled loop does the same
    passes (:func:`toonbake.kernels.ring_owners`, the same labels); shade
    keeps the numpy form rather than import it."""
    if "toonbake.kernels" in sys.modules and np.issubdtype(np.asarray(labels).dtype, np.signedinteger):
        from toonbake.kernels import ring_owners as compiled, ring_texels

        if np.shape(ring) != np.shape(labels):
            raise ValueError(f"ring_owners: a ring of {np.shape(ring)} for labels of {np.shape(labels)}")
        padded = np.zeros((labels.shape[0] + 2, labels.shape[1] + 2), labels.dtype)
        padded[1:-1, 1:-1] = labels  # np.pad does the same, 3x slower
        ring = np.ascontiguousarray(ring, dtype=np.bool_)
        count = int(np.count_nonzero(ring))
        i, j = np.empty(count, np.int64), np.empty(count, np.int64)
        ring_texels(ring, i, j)
        compiled(padded, i, j)
        return padded[1:-1, 1:-1]
    padded = np.pad(labels, 1)
    i, j = np.nonzero(ring)
    i, j = i + 1, j + 1
    none = np.iinfo(padded.dtype).max
    while len(i):
        highest = padded[i - 1, j - 1].copy()
        lowest = np.where(highest > 0, highest, none)
        for dy in (-1, 0, 1):
            for dx in (-1, 0, 1):
                near = padded[i + dy, j + dx]
                np.maximum(highest, near, out=highest)
                np.minimum(lowest, np.where(near > 0, near, none), out=lowest)
        reached = highest > 0
        if not reached.any():
            break
        sole = reached & (lowest == highest)
        padded[i[sole], j[sole]] = highest[sole]
        i, j = i[~reached], j[~reached]
    return padded[1:-1, 1:-1]
