import doctest
import hashlib
import os

import pytest
from conftest import files_in

from toonbake import outputs
from toonbake.errors import OptionError
from toonbake.outputs import OutputPlan, OutputSet, depfile_text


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


def test_plan_refuses_an_output_named_twice_or_naming_an_input(tmp_path):
    plan = OutputPlan(param="pattern")
    plan.read(tmp_path / "in.png", "the input NORMALS")
    plan.read(tmp_path / "mask.png")
    plan.write(tmp_path / "a.png")
    plan.check()
    plan.write(os.path.join(str(tmp_path), "sub", "..", "a.png"))  # the same file, spelled otherwise
    with pytest.raises(OptionError, match="is named twice as an output") as info:
        plan.check()
    assert info.value.param == "pattern"
    for path, what in ((tmp_path / "in.png", "the input NORMALS"), (tmp_path / "mask.png", "one of the inputs")):
        plan = OutputPlan()
        plan.read(tmp_path / "in.png", "the input NORMALS")
        plan.read(tmp_path / "mask.png")
        plan.depfile(path)
        with pytest.raises(OptionError) as info:
            plan.check()
        assert (info.value.param, info.value.detail) == ("output", f"{path} is {what}")


def test_plan_lists_outputs_in_order_and_writes_the_depfile_of_its_targets(tmp_path):
    plan = OutputPlan()
    for name in ("a.in", None, "b.in", "a.in"):
        plan.read(None if name is None else tmp_path / name)
    plan.write(tmp_path / "x.png")
    plan.depfile(tmp_path / "x.d")
    plan.write(None)
    plan.write(tmp_path / "shader.glsl", target=False)
    plan.write(tmp_path / "x.json")
    assert plan.inputs == [str(tmp_path / "a.in"), str(tmp_path / "b.in")]
    assert plan.outputs == [str(tmp_path / n) for n in ("x.png", "x.d", "shader.glsl", "x.json")]
    assert plan.targets == [str(tmp_path / n) for n in ("x.png", "x.json")]
    with OutputSet() as out:
        plan.write_depfile(out, [str(tmp_path / "ramp.png"), None])
    expected = depfile_text(plan.targets, [str(tmp_path / n) for n in ("a.in", "b.in", "ramp.png")])
    assert (tmp_path / "x.d").read_text() == expected
    assert files_in(tmp_path) == ["x.d"]  # the plan itself writes nothing else


def test_plan_without_a_depfile_writes_none(tmp_path):
    plan = OutputPlan()
    plan.write(tmp_path / "x.png")
    with OutputSet() as out:
        plan.write_depfile(out)
    assert files_in(tmp_path) == []


def test_plan_digest_is_the_files_sha256(tmp_path):
    (tmp_path / "a.bin").write_bytes(b"toonbake")
    plan = OutputPlan()
    assert plan.digest(None) is None
    assert plan.digest(tmp_path / "a.bin") == {
        "path": str(tmp_path / "a.bin"),
        "sha256": hashlib.sha256(b"toonbake").hexdigest(),
    }


def test_plan_docstring_example_runs():
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner()
    for test in finder.find(outputs.OutputPlan, "OutputPlan", globs=vars(outputs)):
        runner.run(test)
    assert runner.summarize(verbose=False).attempted > 0 and runner.summarize(verbose=False).failed == 0
