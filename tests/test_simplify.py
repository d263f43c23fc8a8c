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
