"""The Examples sections of the library's docstrings run, module by module
(the README's "Python API" points to them; they are part of the API's
contract, so a drifted example fails here)."""

import doctest
import importlib
import pkgutil

import pytest

import toonbake

MODULES = ["toonbake"] + sorted(f"toonbake.{m.name}" for m in pkgutil.iter_modules(toonbake.__path__))


@pytest.mark.parametrize("name", MODULES)
def test_docstring_examples_run(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # an example that writes a relative file writes it here
    module = importlib.import_module(name)
    finder = doctest.DocTestFinder(exclude_empty=True)
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for test in finder.find(module, name):
        runner.run(test)
    failed, attempted = runner.summarize(verbose=False)
    assert failed == 0, f"{failed} of {attempted} examples in {name} failed (run python -m doctest -v on it)"


def test_every_public_name_has_a_runnable_example():
    """Each exported function documents Parameters, Returns and Examples
    (numpydoc), except the modules themselves and the names whose docstrings
    their own modules' authors keep (bake, BakeSettings, write_bake)."""
    kept_elsewhere = {"bake", "BakeSettings", "write_bake", "ramps", "__version__"}
    for name in sorted(set(toonbake.__all__) - kept_elsewhere):
        value = getattr(toonbake, name)
        function = getattr(value, "__wrapped__", value)
        doc = function.__doc__ or ""
        for section in ("Parameters\n", "Returns\n", "Examples\n"):
            assert section in doc, f"toonbake.{name}: its docstring has no {section.strip()} section"
        assert ">>> " in doc.split("Examples\n", 1)[1], f"toonbake.{name}: no example to run"
