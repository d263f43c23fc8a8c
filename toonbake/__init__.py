"""toonbake: bake object-space normal maps from high-poly meshes onto
simplified, UV-unwrapped low-poly meshes, and shade them in the cartoon style
of Lee, Lee & Lee, "Cartoon Rendering for Bump Mapped Object".

The shared conventions (image rows, UV origin, normal encoding, dtypes) are
written once in :mod:`toonbake.conventions`. Each pipeline stage is a module
of pure array functions; each native backend is imported in one module only
(embreex in :mod:`toonbake.rays`, xatlas in :mod:`toonbake.unwrap`, numba in
:mod:`toonbake.jit`,
OpenImageIO in :mod:`toonbake.imageio`, trimesh in :mod:`toonbake.meshio`).

The house
    Stage modules, each what one command does, stand over foundation
    modules they share, and never import one another: ``bake`` (with its
    parts: ``maps``, ``ao``, ``curvature``, ``unwrap``, ``simplify``,
    ``groups``, ``udim``, ``bakefiles``), ``shade``, ``sweep``,
    ``billboard``, ``preview`` and ``viewer`` (with ``live``). The
    foundations import no stage: :mod:`toonbake.geometry` (mesh arrays),
    :mod:`toonbake.camera` (views, cameras, traces), :mod:`toonbake.imageio`
    and :mod:`toonbake.meshio` (files), :mod:`toonbake.toon` (the paper's
    equations and the toon controls every shading stage uses), and the
    smaller ones (``rays``, ``raster``, ``tangent``, ``ramps``, ``outline``,
    ...). :mod:`toonbake.api` and this package are the facade over the
    stages. tests/test_layering.py lists each module's place and checks it.

Public API
    The names of :data:`__all__` (the README's "Python API"): ``load_mesh``,
    ``bake`` with ``BakeSettings``, ``write_bake``, ``shade``, ``sweep``,
    ``billboard``, ``preview``, ``export_glb``, ``read_image``,
    ``write_image``, ``write_shaded`` and the ``ramps`` module.

    They load on first use (PEP 562), so ``import toonbake`` and a command's
    ``--help`` stay instant. ``bake``, ``shade``, ``sweep``, ``billboard``
    and ``preview`` are the stage modules of those names, and each is also
    callable: ``toonbake.shade(normal_map, ramp="three-tone")`` runs
    :func:`toonbake.api.shade` (a normal map from a file or an array, a ramp
    by name or image) while ``toonbake.shade.prepare`` stays the stage's
    array function. (A module and a function cannot share a name in a
    package; the callable module keeps ``from toonbake import shade`` the
    module for the code that imports it so.)

    >>> import toonbake
    >>> sorted(set(toonbake.__all__) - set(dir(toonbake)))
    []
    >>> toonbake.shade.__wrapped__.__module__, toonbake.bake.__wrapped__.__name__
    ('toonbake.api', 'bake')
"""

import importlib
import importlib.util
import types

__version__ = "0.1.0"

# Public name -> (module, attribute; None: the module itself).
_EXPORTS = {
    "load_mesh": ("toonbake.meshio", "load_mesh"),
    "bake": ("toonbake.bake", None),
    "BakeSettings": ("toonbake.bake", "BakeSettings"),
    "write_bake": ("toonbake.bakefiles", "write_bake"),
    "shade": ("toonbake.shade", None),
    "sweep": ("toonbake.sweep", None),
    "billboard": ("toonbake.billboard", None),
    "preview": ("toonbake.preview", None),
    "export_glb": ("toonbake.api", "export_glb"),
    "read_image": ("toonbake.imageio", "read_image"),
    "write_image": ("toonbake.imageio", "write_image"),
    "write_shaded": ("toonbake.imageio", "write_shaded"),
    "ramps": ("toonbake.ramps", None),
}

# Callable stage module -> the function calling it runs.
_CALLS = {
    "toonbake.bake": ("toonbake.bake", "bake"),
    "toonbake.shade": ("toonbake.api", "shade"),
    "toonbake.sweep": ("toonbake.api", "sweep"),
    "toonbake.billboard": ("toonbake.api", "billboard"),
    "toonbake.preview": ("toonbake.api", "preview"),
}

# Only what this installation holds, so ``from toonbake import *`` works (a
# spec lookup per module is a directory listing, not an import).
__all__ = [
    "__version__",
    *sorted(name for name, (module, _) in _EXPORTS.items() if importlib.util.find_spec(module) is not None),
]


def __getattr__(name: str):
    try:
        module, attribute = _EXPORTS[name]
    except KeyError:
        raise AttributeError(f"module 'toonbake' has no attribute {name!r}") from None
    try:
        value = importlib.import_module(module)
    except ModuleNotFoundError as exc:
        if exc.name != module:
            raise
        raise AttributeError(
            f"toonbake.{name} needs the module {module}, which this installation of toonbake lacks"
        ) from None
    if attribute is not None:
        value = getattr(value, attribute)
        globals()[name] = value  # once; the import binds a module's name itself
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


class _CallableStage(types.ModuleType):
    """A stage module that is also the function of its name (:data:`_CALLS`).

    ``__wrapped__`` is that function, so ``inspect.signature`` shows its
    parameters; it is looked up on each call, so importing the stage never
    imports :mod:`toonbake.api`."""

    @property
    def __wrapped__(self):
        module, attribute = _CALLS[self.__name__]
        return getattr(importlib.import_module(module), attribute)

    def __call__(self, *args, **kwargs):
        return self.__wrapped__(*args, **kwargs)

    @property
    def __doc__(self):
        """``help(toonbake.bake)`` opens with the function's numpydoc
        docstring (what a caller of ``toonbake.bake(...)`` needs), then the
        module's notes."""
        import inspect

        own = self.__dict__.get("__doc__") or ""
        try:
            call = inspect.cleandoc(self.__wrapped__.__doc__ or "")
        except Exception:  # a broken import must not break help() itself
            return own
        return f"{call.rstrip()}\n\nThe module\n----------\n{own}" if call else own


def _callable_stage(name: str) -> None:
    """Make the stage module ``name`` (being imported) callable."""
    import sys

    sys.modules[name].__class__ = _CallableStage
