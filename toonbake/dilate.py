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
    # The distance transform is the cost here (~0.4 s on 2048^2), so it runs
    # on a window: around the targets when they are few (missed texels come
    # in small clusters), else around the known texels grown by max_distance.
    # A target's nearest known texel found in a window grown by g around the
    # targets (or around the known texels, for max_distance) is its true
    # nearest whenever it is at most g away; the rest go to the full map.
    if where is not None:
        grow = max(known.shape) // 16 if max_distance is None else int(np.ceil(max_distance)) + 1
        window = _window(target, grow)
    else:
        grow = int(np.ceil(max_distance)) + 1 if max_distance is not None else max(known.shape)
        window = _window(known, grow)
    mask = np.zeros_like(known)
    for r0, r1, c0, c1 in (window, (0, known.shape[0], 0, known.shape[1])):
        sub_known = known[r0:r1, c0:c1]
        fill = target[r0:r1, c0:c1] & ~mask[r0:r1, c0:c1]
        if not sub_known.any() or not fill.any():
            continue
        distance, (ir, ic) = ndimage.distance_transform_edt(~sub_known, return_indices=True)
        fill &= distance <= (max_distance if max_distance is not None else grow)
        grow = max(known.shape) * 2  # the full-map pass accepts any distance
        fr, fc = np.nonzero(fill)
        out[r0 + fr, c0 + fc] = values[r0 + ir[fr, fc], c0 + ic[fr, fc]]
        mask[r0 + fr, c0 + fc] = True
        if where is None or max_distance is not None or (target <= mask).all():
            break
        # Some targets had no known texel in the window: the full map next.
    return out, mask


def _window(mask: np.ndarray, grow: int) -> tuple[int, int, int, int]:
    """Rows and columns of ``mask``'s bounding box grown by ``grow``, clipped."""
    rows = np.flatnonzero(mask.any(axis=1))
    cols = np.flatnonzero(mask.any(axis=0))
    return (max(rows[0] - grow, 0), min(rows[-1] + grow + 1, mask.shape[0]),
            max(cols[0] - grow, 0), min(cols[-1] + grow + 1, mask.shape[1]))
