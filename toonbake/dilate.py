"""Filling empty texels from their nearest filled neighbour (Euclidean).

Used twice by the bake: texels whose rays all missed take the value of the
nearest texel that hit, and the gutters around the charts are padded from
the nearest chart texel so bilinear filtering and mip-maps do not bleed the
background into the charts. Ties in distance resolve the same way every run
(the exact EDT's rule, as scipy's), so outputs stay deterministic.
"""

from __future__ import annotations

import numpy as np


def fill_nearest(
    values: np.ndarray, known: np.ndarray, *, max_distance: float | None = None, where: np.ndarray | None = None
):
    """Copy of ``values`` (H, W, C) whose unknown texels take the value of the
    nearest ``known`` (H, W) texel.

    Only texels within ``max_distance`` texels of a known one are filled, and
    only those in ``where`` (H, W) when given. Returns ``(filled values,
    filled mask)``: the mask marks the texels that were filled.
    """
    known = np.asarray(known, dtype=bool)
    target = ~known if where is None else (np.asarray(where, dtype=bool) & ~known)
    out = np.array(values, copy=True)
    index, mask = nearest_known(known, target, max_distance)
    if len(index):
        height, width = known.shape
        fr, fc = np.divmod(np.flatnonzero(mask), width)
        out[fr, fc] = values[index // width, index % width]
    return out, mask


def nearest_known(
    known: np.ndarray, target: np.ndarray, max_distance: float | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """The nearest ``known`` (H, W) texel of each ``target`` texel (within
    ``max_distance`` texels when given): ``(index (n,) int64 flat indices of
    those known texels, mask (H, W) of the n target texels that have one,
    in row-major order)``.

    The exact Euclidean rule of scipy's ``distance_transform_edt`` (its ties
    too), computed only for the rows holding targets and, with a
    ``max_distance``, only from known texels within reach: padding costs
    what the gutter holds, not the map (:mod:`toonbake.kernels`)."""
    from toonbake import kernels

    height, width = known.shape
    rows = np.flatnonzero(target.any(axis=1))
    if not len(rows) or not known.any():
        return np.zeros(0, np.int64), np.zeros_like(known)
    reach = height if max_distance is None else int(np.floor(max_distance))
    column = np.empty((height, width), np.int32)
    kernels.column_nearest(known, reach, column)
    nearest = np.full(height * width, -1, np.int32)  # flat indices: below 2^31 texels
    kernels.row_nearest(
        column, target, rows.astype(np.int64), -1.0 if max_distance is None else float(max_distance), nearest
    )
    mask = nearest >= 0
    return nearest[mask].astype(np.int64), mask.reshape(height, width)
