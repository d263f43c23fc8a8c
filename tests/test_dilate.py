import numpy as np
from scipy import ndimage

from toonbake.dilate import fill_nearest


def check(values, known, where, max_distance):
    """Every filled texel took the value of a known texel at the least
    distance (ties may pick either), and exactly the right texels were filled."""
    got, mask = fill_nearest(values, known, max_distance=max_distance, where=where)
    d = ndimage.distance_transform_edt(~known)
    target = (~known if where is None else where & ~known) & (d <= (np.inf if max_distance is None else max_distance))
    assert np.array_equal(mask, target)
    assert np.array_equal(got[~mask], values[~mask])
    # values[..., 0] is a unique id per texel: recover each source texel.
    source = got[mask][:, 0].astype(int)
    sr, sc = np.divmod(source, values.shape[1])
    assert known[sr, sc].all()
    tr, tc = np.nonzero(mask)
    assert np.allclose(np.hypot(sr - tr, sc - tc), d[mask])


def test_fill_takes_the_nearest_known_texel_in_windows_and_beyond():
    rng = np.random.default_rng(5)
    h, w = 300, 260
    values = np.zeros((h, w, 3))
    values[..., 0] = np.arange(h * w).reshape(h, w)
    known = np.zeros((h, w), bool)
    known[40:120, 30:90] = True
    known[200:260, 150:240] = rng.uniform(size=(60, 90)) > 0.3  # holes inside
    check(values, known, None, 6)
    check(values, known, None, None)
    check(values, known, np.ones((h, w), bool), None)
    # Targets far from any known texel (beyond the first window) too.
    where = np.zeros((h, w), bool)
    where[280:290, 5:10] = True
    where[210:212, 160:162] = True
    check(values, known, where, None)
