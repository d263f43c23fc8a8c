"""toonbake: bake object-space normal maps from high-poly meshes onto
simplified, UV-unwrapped low-poly meshes, and shade them in the cartoon style
of Lee, Lee & Lee, "Cartoon Rendering for Bump Mapped Object".

The shared conventions (image rows, UV origin, normal encoding, dtypes) are
written once in :mod:`toonbake.conventions`. Each pipeline stage is a module
of pure array functions; each native backend is imported in one module only
(embreex in :mod:`toonbake.rays`, xatlas in :mod:`toonbake.unwrap`, numba in
:mod:`toonbake.jit`,
OpenImageIO in :mod:`toonbake.imageio`, trimesh in :mod:`toonbake.meshio`).

The package imports nothing heavy at import time, so a command's ``--help``
stays instant; import the stage modules you use.
"""

__version__ = "0.1.0"
