import os

import pytest

from conftest import files_in
from toonbake.outputs import OutputSet, depfile_text


def test_outputs_appear_together_on_success(tmp_path):
    with OutputSet() as out:
        for name in ("a.txt", "sub/b.txt"):
            tmp = out.reserve(tmp_path / name)
            assert os.path.dirname(tmp) == os.path.dirname(os.path.abspath(tmp_path / name))
            with open(tmp, "w") as fh:
                fh.write(name)
        assert files_in(tmp_path) != ["a.txt", "sub/b.txt"]  # still temporaries
    assert files_in(tmp_path) == ["a.txt", "sub/b.txt"]
    assert (tmp_path / "sub/b.txt").read_text() == "sub/b.txt"
    assert oct(os.stat(tmp_path / "a.txt").st_mode & 0o777) != "0o600"


def test_failure_removes_temporaries_and_keeps_old_outputs(tmp_path):
    (tmp_path / "a.txt").write_text("old")
    with pytest.raises(RuntimeError):
        with OutputSet() as out:
            with open(out.reserve(tmp_path / "a.txt"), "w") as fh:
                fh.write("new")
            raise RuntimeError("boom")
    assert files_in(tmp_path) == ["a.txt"]
    assert (tmp_path / "a.txt").read_text() == "old"


def test_depfile_escapes_like_gcc():
    text = depfile_text(["out/a b.exr", "out/c.png"], ["in/x$y.obj", "in/r#1.png", "in/x$y.obj"])
    assert text == "out/a\\ b.exr out/c.png: \\\n in/x$$y.obj \\\n in/r\\#1.png\n\nin/x$$y.obj:\n\nin/r\\#1.png:\n"
