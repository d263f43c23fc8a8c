import numpy as np
import pytest

from toonbake import procedural
from toonbake.simplify import DECIMATORS, decimate


@pytest.mark.parametrize("decimator", DECIMATORS)
def test_decimators_reach_the_face_count_and_stay_on_the_sphere(decimator):
    if decimator == "meshoptimizer":
        pytest.importorskip("meshoptimizer")
    s = procedural.icosphere(4)  # 5120 faces, vertices on the unit sphere
    v, f = decimate(s.vertices, s.faces, 500, decimator=decimator)
    assert abs(len(f) - 500) <= 10
    assert f.min() == 0 and f.max() == len(v) - 1  # no unreferenced vertices
    r = np.linalg.norm(v, axis=1)
    if decimator == "meshoptimizer":
        assert np.abs(r - 1).max() < 1e-15  # it keeps input vertices, exactly
    else:
        assert np.abs(r - 1).max() < 0.02  # quadric-optimal positions move off the sphere by little
    c = v[f]
    normal = np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0])
    assert np.all(np.einsum("ij,ij->i", normal, c.mean(axis=1)) > 0)  # winding kept: outward


def test_unknown_decimator_is_a_value_error_naming_the_choices():
    s = procedural.icosphere(2)
    with pytest.raises(ValueError, match="fast-simplification, meshoptimizer"):
        decimate(s.vertices, s.faces, 50, decimator="nope")


def test_missing_meshoptimizer_is_an_option_error(monkeypatch):
    import sys

    from toonbake.errors import OptionError

    monkeypatch.setitem(sys.modules, "meshoptimizer", None)  # import fails
    s = procedural.icosphere(2)
    with pytest.raises(OptionError, match="decimator: meshoptimizer needs"):
        decimate(s.vertices, s.faces, 50, decimator="meshoptimizer")


def test_two_stage_decimation_keeps_the_surface_closed_and_as_close(monkeypatch):
    """Large meshes decimate in two stages, their halves side by side
    (TWO_STAGE_FACES, lowered here for an 82k-face bumpy sphere): the halves
    join along the cut into a closed surface (every edge on two faces, one
    piece), at the face count, the same run to run, and on average closer
    to the bumpy sphere than fast-simplification in one pass (as measured
    on the bench's 328k- and 1.3M-face spheres)."""
    from toonbake import simplify

    s = procedural.icosphere(6)  # 81920 faces

    def bumpy(u):
        return 1 + 0.02 * np.sin(20 * u[:, 0]) * np.sin(20 * u[:, 1]) * np.sin(20 * u[:, 2])

    def mean_error(v, f):
        """Mean radial distance to the bumpy sphere of area-uniform samples of (v, f)."""
        rng = np.random.default_rng(0)
        c = v[f]
        area = np.linalg.norm(np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), axis=1)
        face = rng.choice(len(f), 50000, p=area / area.sum())
        r1, r2 = np.sqrt(rng.random(50000)), rng.random(50000)
        p = (1 - r1)[:, None] * c[face, 0] + (r1 * (1 - r2))[:, None] * c[face, 1] + (r1 * r2)[:, None] * c[face, 2]
        r = np.linalg.norm(p, axis=1)
        return np.abs(r - bumpy(p / r[:, None])).mean()

    v0 = s.vertices * bumpy(s.vertices)[:, None]
    one_v, one_f = decimate(v0, s.faces, 2000)
    monkeypatch.setattr(simplify, "TWO_STAGE_FACES", 1000)
    v, f = decimate(v0, s.faces, 2000)
    again = decimate(v0, s.faces, 2000)
    assert np.array_equal(v, again[0]) and np.array_equal(f, again[1])
    assert abs(len(f) - 2000) <= 10
    edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    assert (counts == 2).all()  # closed: the cut welded shut, no seam left open
    assert len(v) - len(counts) + len(f) == 2  # Euler characteristic of a sphere: one piece, no handles
    assert mean_error(v, f) < mean_error(one_v, one_f)  # 0.0017 against 0.0027


def test_two_stage_decimation_of_a_flat_plane_splits_by_rank():
    """Most faces' centroids on the median (a dense flat plane under a tall
    spike: z is the longest axis and nearly every centroid sits at z = 0)
    still make two halves, by rank: the decimation reaches its count."""
    n = 320
    x, y = np.meshgrid(np.arange(n + 1), np.arange(n + 1))
    v = np.stack([x.ravel(), y.ravel(), np.zeros(x.size)], axis=1).astype(float)
    idx = np.arange((n + 1) ** 2).reshape(n + 1, n + 1)
    a, b, c, d = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel(), idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    f = np.concatenate([np.stack([a, b, d], 1), np.stack([a, d, c], 1)])
    v = np.vstack([v, [[0, 0, 1000], [1, 0, 1000], [0, 1, 1000]]])  # z becomes the longest axis: most centroids at 0
    f = np.vstack([f, [[len(v) - 3, len(v) - 2, len(v) - 1]]])
    out_v, out_f = decimate(v, f, 5000)
    assert abs(len(out_f) - 5000) <= 50
    assert np.abs(out_v[:, 2]).max() <= 1000
