"""Filling empty texels from their nearest filled neighbour (Euclidean).

Used twice by the bake: texels whose rays all missed take the value of the
nearest texel that hit, and the gutters around the charts are padded from
the nearest chart texel so bilinear filtering and mip-maps do not bleed the
background into the charts. Ties in distance resolve the same way every run
(scipy's exact EDT), so outputs stay deterministic.
"""

from __future__ import annotations

import numpy as np
from scipy import ndimage


def fill_nearest(values: np.ndarray, known: np.ndarray, *, max_distance: float | None = None, where: np.ndarray | None = None):
    """Copy of ``values`` (H, W, C) whose unknown texels take the value of the
    nearest ``known`` (H, W) texel.

    Only texels within ``max_distance`` texels of a known one are filled, and
    only those in ``where`` (H, W) when given. Returns ``(filled values,
    filled mask)``: the mask marks the texels that were filled.
    """
    known = np.asarray(known, dtype=bool)
    target = ~known if where is None else (np.asarray(where, dtype=bool) & ~known)
    out = np.array(values, copy=True)
    if not known.any() or not target.any():
        return out, np.zeros_like(known)
    rows, cols = np.nonzero(known)
    # Work on the known texels' bounding box grown by max_distance: the
    # distance transform is the cost here, and charts rarely fill the map.
    grow = int(np.ceil(max_distance)) + 1 if max_distance is not None else max(known.shape)
    r0, r1 = max(rows.min() - grow, 0), min(rows.max() + grow + 1, known.shape[0])
    c0, c1 = max(cols.min() - grow, 0), min(cols.max() + grow + 1, known.shape[1])
    sub_known = known[r0:r1, c0:c1]
    distance, (ir, ic) = ndimage.distance_transform_edt(~sub_known, return_indices=True)
    fill = target[r0:r1, c0:c1]
    if max_distance is not None:
        fill &= distance <= max_distance
    fr, fc = np.nonzero(fill)
    out[r0 + fr, c0 + fc] = values[r0 + ir[fr, fc], c0 + ic[fr, fc]]
    mask = np.zeros_like(known)
    mask[r0 + fr, c0 + fc] = True
    return out, mask
