"""The package's friendly functions: what ``toonbake.shade(...)``,
``toonbake.sweep(...)``, ``toonbake.billboard(...)``, ``toonbake.preview(...)``
and ``toonbake.export_glb(...)`` run (see :mod:`toonbake`).

The stage modules take the arrays their stage needs (a prepared stencil, a
:class:`~toonbake.ramps.Ramp`, a ray scene, a camera). These functions take
what a user holds instead: a file path, an :class:`~toonbake.imageio.Image`
or an array for a normal map; a :class:`~toonbake.meshio.Mesh` or a path for a
mesh; a built-in ramp name, an image file or texels for a ramp. They resolve
the defaults as the command of the same name does (its light, edge step
``"auto"``, silhouette and seam rings from the map's header) and return
arrays; nothing is written except by :func:`export_glb`.
"""

from __future__ import annotations

import inspect
import os

import numpy as np

#: The default light of ``shade``, ``sweep``'s fixed lights and ``preview``:
#: (right, up, front) in y-up terms, turned into the ``up`` frame where there is one.
DEFAULT_LIGHT = (0.3, 0.6, 1.0)


def _mesh(mesh):
    """A :class:`~toonbake.meshio.Mesh` as is, or one loaded from a path."""
    from toonbake.meshio import Mesh, load_mesh

    return mesh if isinstance(mesh, Mesh) else load_mesh(mesh)


def _normal_map(normal_map) -> tuple[np.ndarray, dict]:
    """``(pixels (H, W, C) float32, header attributes)`` of a path, an Image
    or an array (which has no header)."""
    from toonbake.imageio import Image
    from toonbake.textures import check_normal_map

    if isinstance(normal_map, (str, os.PathLike)):
        from toonbake.imageio import read_normal_map

        return read_normal_map(normal_map)
    if isinstance(normal_map, Image):
        return check_normal_map(normal_map.pixels), dict(normal_map.attributes)
    return check_normal_map(normal_map), {}


def _ramps(ramp, edge_ramp, *, base_color, edge_threshold, no_edges):
    """``(shade ramp, edge ramp or None)`` as ``toonbake shade --ramp
    --edge-ramp --edge-threshold --no-edges`` choose them; ``ramp`` and
    ``edge_ramp`` may also be :class:`~toonbake.ramps.Ramp` objects or
    texels (:func:`toonbake.ramps.as_ramp`)."""
    from toonbake import ramps

    named = isinstance(ramp, (str, os.PathLike))
    edge_file = isinstance(edge_ramp, (str, os.PathLike))
    # choose() holds the edge rules (packed row 1, the step's threshold, the
    # contradictions); a ramp given as an object takes the built-in's place there.
    choice = ramps.choose(
        os.fspath(ramp) if named else "two-tone",
        base_color=base_color if named else None,
        edge_ramp=os.fspath(edge_ramp) if edge_file else None,
        edge_threshold=edge_threshold,
        no_edges=no_edges and (edge_file or edge_ramp is None),
    )
    shade_ramp = choice.shade if named else ramps.as_ramp(ramp, base_color=base_color or ramps.DEFAULT_BASE_COLOR)
    edge = choice.edge
    if edge_ramp is not None and not edge_file:
        if no_edges:
            from toonbake.errors import OptionError

            raise OptionError("edge_ramp", "contradicts --no-edges")
        edge = (
            edge_ramp
            if isinstance(edge_ramp, ramps.Ramp)
            else ramps.Ramp(np.asarray(edge_ramp, np.float32), name="edge ramp")
        )
    return shade_ramp, edge


def _split(options: dict) -> tuple[dict, dict]:
    """Keyword options as ``(shade.prepare's, shade.shade_prepared's)``
    (``filter`` and ``jobs`` go to both); TypeError for one neither takes."""
    from toonbake import shade

    stencil = set(inspect.signature(shade.prepare).parameters) - {"pixels", "edge_ramp", "silhouette", "seam_rings"}
    colour = set(inspect.signature(shade.shade_prepared).parameters) - {"prepared", "light", "ramp"}
    unknown = sorted(set(options) - stencil - colour)
    if unknown:
        raise TypeError(f"unexpected keyword argument {unknown[0]!r}")
    return {k: v for k, v in options.items() if k in stencil}, {k: v for k, v in options.items() if k in colour}


def _from_header(pixels, attributes, silhouette, seam_rings):
    """``silhouette`` and ``seam_rings`` as given, or (None) as the map's
    header and alpha say, as the commands read them."""
    from toonbake import shade

    if silhouette is None:
        silhouette = shade.detect_silhouette(pixels, attributes)
    if seam_rings is None:
        seam_rings = shade.header_seam_rings(attributes)
    return silhouette, seam_rings


def _prepare(normal_map, edge, options: dict, *, silhouette, seam_rings):
    """:func:`toonbake.shade.prepare` of a normal map with the command's defaults."""
    from toonbake import shade

    pixels, attributes = _normal_map(normal_map)
    stencil = dict(options)
    stencil.setdefault("edge_step", "auto")
    silhouette, seam_rings = _from_header(pixels, attributes, silhouette, seam_rings)
    return shade.prepare(pixels, edge_ramp=edge, silhouette=silhouette, seam_rings=seam_rings, **stencil)


def shade(
    normal_map,
    light=DEFAULT_LIGHT,
    *,
    ramp="two-tone",
    edge_ramp=None,
    base_color=None,
    edge_threshold=None,
    no_edges: bool = False,
    silhouette: bool | None = None,
    seam_rings: int | None = None,
    **options,
) -> np.ndarray:
    """Cartoon-shade a normal map, as ``toonbake shade`` does.

    The paper's equations 1-5 (:mod:`toonbake.shade`): Laplacian edges of the
    encoded normals, the shade ramp at N.L, the edge ramp at 1 - M,
    C' = C x W.

    Parameters
    ----------
    normal_map : str, os.PathLike, Image or (H, W, 3|4) array
        An object-space normal map, ``RGB = (N + 1) / 2``, alpha = coverage
        (a file as ``bake`` or ``billboard`` write it, or its pixels).
    light : sequence
        One light ``(x, y, z)`` or ``(x, y, z, intensity)`` in the map's
        object space, or a list of them (normalised).
    ramp : str, os.PathLike, Ramp or array_like
        A built-in ramp name (``"two-tone"``, ``"three-tone"``,
        ``"cool-warm"``), a ramp image file (n x 1, or the packed n x 2 form
        whose row 1 is the edge ramp), a :class:`~toonbake.ramps.Ramp` or
        its ``(n, 3)`` texels (display sRGB values).
    edge_ramp : str, os.PathLike, Ramp, array_like or None
        An n x 1 edge-weight ramp; None: the built-in step at
        ``edge_threshold`` (default 0.03), or a packed ramp's row 1.
    base_color : sequence of 3 floats or None
        The colour the built-in ramps are tinted with.
    edge_threshold : float or None
        The built-in edge ramp's outline threshold on M.
    no_edges : bool
        Draw no edges (W = 1).
    silhouette, seam_rings : bool, int or None
        The stencil's rules (:mod:`toonbake.shade`); None: from the map's
        header (a file or an Image), else detected from its alpha.
    **options
        Any other keyword of :func:`toonbake.shade.prepare` or
        :func:`toonbake.shade.shade_prepared`: ``filter``, ``ndl``,
        ``edge_width``, ``edge_step`` (default ``"auto"``), ``edge_color``,
        ``despeckle``, ``merge_lines``, ``line_mask``, ``curvature``,
        ``view``, ``albedo``, ``occlusion``, ``shadow_color``, ``specular``,
        ``specular_color``, ``rim``, ``rim_color``, ``jobs``.

    Returns
    -------
    (H, W, 4) float32
        Display (sRGB-encoded) RGB and straight alpha; write it with
        :func:`toonbake.write_shaded`.

    Examples
    --------
    A flat map (every normal +z) lit from the front takes the ramp's lit
    colour; lit from behind, its shadow colour:

    >>> import numpy as np, toonbake
    >>> flat = np.tile(np.float32([0.5, 0.5, 1.0, 1.0]), (8, 8, 1))
    >>> two_tone = toonbake.ramps.builtin("two-tone").values
    >>> lit = toonbake.shade(flat, (0, 0, 1), ramp="two-tone")
    >>> lit.shape, bool(np.all(lit[..., :3] == two_tone[-1]))
    ((8, 8, 4), True)
    >>> dark = toonbake.shade(flat, (0, 0, -1), ramp="two-tone")
    >>> bool(np.all(dark[..., :3] == two_tone[0]))
    True
    """
    from toonbake import shade as shading

    shade_ramp, edge = _ramps(ramp, edge_ramp, base_color=base_color, edge_threshold=edge_threshold, no_edges=no_edges)
    stencil, colour = _split(options)
    shading.light_list(light)  # a bad light fails before the work
    prepared = _prepare(normal_map, edge, stencil, silhouette=silhouette, seam_rings=seam_rings)
    return shading.shade_prepared(prepared, light, ramp=shade_ramp, **colour)


def sweep(
    normal_map,
    frames: int = 24,
    *,
    elevation: float = 30.0,
    start_azimuth: float = 0.0,
    up: str = "y",
    lights=(),
    ramp="two-tone",
    edge_ramp=None,
    base_color=None,
    edge_threshold=None,
    no_edges: bool = False,
    silhouette: bool | None = None,
    seam_rings: int | None = None,
    **options,
) -> list[np.ndarray]:
    """An animated light sweep, as ``toonbake sweep`` computes its frames.

    Frame ``k`` is :func:`shade` lit from azimuth ``start_azimuth + 360 k /
    frames`` at ``elevation`` degrees about the ``up`` axis
    (:mod:`toonbake.sweep`); the light-independent work is done once.

    Parameters
    ----------
    normal_map : str, os.PathLike, Image or (H, W, 3|4) array
        As :func:`shade` takes it.
    frames : int
        How many frames (1 or more).
    elevation, start_azimuth : float
        Degrees.
    up : str
        The up axis (:data:`toonbake.conventions.UP_AXES`); it also sets the
        default view vector of ``specular`` and ``rim``
        (:func:`toonbake.sweep.front_view`).
    lights : sequence
        Fixed lights ``(x, y, z[, intensity])`` added to every frame.
    ramp, edge_ramp, base_color, edge_threshold, no_edges, silhouette, seam_rings, **options
        As :func:`shade`.

    Returns
    -------
    list of (H, W, 4) float32
        The frames in order, display RGB and straight alpha.

    Examples
    --------
    >>> import numpy as np, toonbake
    >>> flat = np.tile(np.float32([0.5, 0.5, 1.0, 1.0]), (4, 4, 1))
    >>> frames = toonbake.sweep(flat, 4, elevation=0.0)
    >>> len(frames), frames[0].shape
    (4, (4, 4, 4))
    >>> # Azimuth 0 lights the front (lit), azimuth 180 the back (shadow).
    >>> bool(frames[0][0, 0, 0] > frames[2][0, 0, 0])
    True
    """
    from toonbake import shade as shading, sweep as sweeping

    shade_ramp, edge = _ramps(ramp, edge_ramp, base_color=base_color, edge_threshold=edge_threshold, no_edges=no_edges)
    stencil, colour = _split(options)
    colour.setdefault("view", sweeping.front_view(up))
    moving = sweeping.sweep_lights(frames, elevation=elevation, start_azimuth=start_azimuth, up=up)
    fixed = [tuple(light) for light in lights]
    prepared = _prepare(normal_map, edge, stencil, silhouette=silhouette, seam_rings=seam_rings)
    return [shading.shade_prepared(prepared, [tuple(m.light), *fixed], ramp=shade_ramp, **colour) for m in moving]


def billboard(
    mesh,
    view="front",
    *,
    size: int = 512,
    up: str = "y",
    samples: int = 1,
    back_faces: str = "flip",
    crease_angle: float = 60.0,
    margin: float | None = None,
    threads: int | None = None,
) -> np.ndarray:
    """An object-space normal map of a mesh as seen from a view, as
    ``toonbake billboard`` renders it (the paper's Fig. 7).

    Parameters
    ----------
    mesh : Mesh, str or os.PathLike
        The mesh, or a file :func:`toonbake.load_mesh` reads.
    view : str or sequence
        A name (``front``, ``right``, ``back``, ``left``, ``top``,
        ``bottom``), ``"AZ,EL"`` or ``(azimuth, elevation)`` in degrees, or a
        direction towards the camera (:func:`toonbake.billboard.as_view`).
    size : int
        Width and height in pixels.
    up : str
        The up axis (:data:`toonbake.conventions.UP_AXES`).
    samples : int
        Samples per pixel (anti-aliasing of the silhouette).
    back_faces : str
        ``"flip"`` or ``"keep"`` (:mod:`toonbake.billboard`).
    crease_angle : float
        Degrees, for the normals of a mesh whose file has none.
    margin : float or None
        Framing margin, a fraction of the bounding sphere's radius
        (default :data:`toonbake.billboard.DEFAULT_MARGIN`).
    threads : int or None
        Embree threads (default: one per core).

    Returns
    -------
    (size, size, 4) float32
        ``RGB = (N + 1) / 2`` in object space, A = coverage (background
        0.5 grey, alpha 0); :func:`shade` outlines its silhouette.

    Examples
    --------
    >>> import numpy as np, toonbake
    >>> from toonbake import procedural
    >>> normals = toonbake.billboard(procedural.icosphere(3), "front", size=16)
    >>> normals.shape, float(normals[0, 0, 3]), float(normals[8, 8, 3])
    ((16, 16, 4), 0.0, 1.0)
    >>> # The sphere's centre faces the camera: N = +z there.
    >>> bool(np.allclose(2 * normals[8, 8, :3] - 1, (0, 0, 1), atol=0.2))
    True
    """
    from toonbake import billboard as billboards

    margin = billboards.DEFAULT_MARGIN if margin is None else margin
    return billboards.render(
        _mesh(mesh),
        view,
        size=size,
        up=up,
        margin=margin,
        samples=samples,
        back_faces=back_faces,
        crease_angle=crease_angle,
        threads=threads,
    )


def preview(
    low,
    normal_map=None,
    *,
    view="30,20",
    size=512,
    light=None,
    up: str = "y",
    projection: str = "orthographic",
    fov: float = 35.0,
    samples: int = 1,
    crease_angle: float = 60.0,
    ramp="two-tone",
    edge_ramp=None,
    base_color=None,
    edge_threshold=None,
    no_edges: bool = False,
    silhouette: bool | None = None,
    seam_rings: int | None = None,
    **style,
) -> np.ndarray:
    """The low mesh with its normal map shaded live, as ``toonbake preview
    --normal-map`` renders it (``--shading fragment``, without outlines).

    Parameters
    ----------
    low : Mesh, str or os.PathLike
        The low mesh with UVs (as ``bake`` wrote it: ``NAME.low.obj``).
    normal_map : str, os.PathLike, Image, (h, w, 3|4) array or None
        Its object-space normal map; None shades the mesh's own normals.
    view : str or sequence
        As :func:`billboard` takes it; the default looks from azimuth 30,
        elevation 20.
    size : int or (int, int)
        The image's size, or (width, height), in pixels.
    light : sequence or None
        As :func:`shade` takes it; None: :data:`DEFAULT_LIGHT` in the
        ``up`` frame.
    up, projection, fov, samples, crease_angle
        The camera (:mod:`toonbake.preview`): the up axis,
        ``"orthographic"`` or ``"perspective"`` with its full angle in
        degrees, samples per pixel, and the crease angle of a mesh without
        normals.
    ramp, edge_ramp, base_color, edge_threshold, no_edges, silhouette, seam_rings
        As :func:`shade`.
    **style
        Any other field of :class:`toonbake.preview.Style` (``filter``,
        ``edge_width``, ``edge_step``, ``specular``, ``rim``, ...).

    Returns
    -------
    (H, W, 4) float32
        Display RGB, straight alpha = the mesh's coverage of each pixel.

    Examples
    --------
    A flat quad facing +z, seen from the front and lit from there:

    >>> import numpy as np, toonbake
    >>> from toonbake import procedural
    >>> flat = np.tile(np.float32([0.5, 0.5, 1.0, 1.0]), (8, 8, 1))
    >>> rgba = toonbake.preview(procedural.quad(), flat, view="front", size=(12, 10), light=(0, 0, 1))
    >>> rgba.shape, float(rgba[5, 6, 3])
    ((10, 12, 4), 1.0)
    """
    from toonbake import preview as previews, shade as shading
    from toonbake.conventions import from_up_frame

    mesh = _mesh(low)
    width, height = (size, size) if np.ndim(size) == 0 else size
    light = from_up_frame(DEFAULT_LIGHT, up) if light is None else light
    shade_ramp, edge = _ramps(ramp, edge_ramp, base_color=base_color, edge_threshold=edge_threshold, no_edges=no_edges)
    pixels = None
    if normal_map is not None:
        previews.require_uvs(mesh, "the low mesh")
        pixels, attributes = _normal_map(normal_map)
        silhouette, seam_rings = _from_header(pixels, attributes, silhouette, seam_rings)
    look = previews.Style(shade_ramp, edge, seam_rings=seam_rings or 0, **style)
    shading.light_list(light)
    scene = previews.MeshScene(mesh, crease_angle=crease_angle)
    camera = previews.make_camera(
        view, previews.framing_sphere(mesh), width=int(width), height=int(height), up=up, projection=projection, fov=fov
    )
    render = previews.render_fragment(
        scene, camera, look, light, normal_map=pixels, silhouette=bool(silhouette), samples=samples
    )
    return render.rgba


def _image_bytes(image, *, normal_map: bool, option: str) -> bytes:
    """PNG or JPEG file bytes to embed: a file's as they are, or an array
    encoded (a texture as 8-bit sRGB, a normal map as 16-bit linear)."""
    from toonbake import gltf

    if isinstance(image, (bytes, bytearray)):
        return bytes(image)
    if isinstance(image, (str, os.PathLike)):
        return gltf.read_embeddable(image, option=option, min_channels=3 if normal_map else 1).data
    from toonbake.imageio import Image

    pixels = image.pixels if isinstance(image, Image) else np.asarray(image, np.float32)
    if normal_map:
        return gltf.png_bytes(pixels, dtype="uint16")
    import tempfile

    from toonbake.imageio import write_shaded

    with tempfile.TemporaryDirectory(prefix="toonbake-") as folder:
        path = os.path.join(folder, "texture.png")
        write_shaded(path, pixels, bits=8)
        with open(path, "rb") as fh:
            return fh.read()


def export_glb(
    path, low, texture, *, normal_map=None, material: str = "unlit", up: str = "y", name: str | None = None, **options
) -> int:
    """Write a GLB of the low mesh textured with its toon atlas, as
    ``toonbake export`` does (object-space maps; :mod:`toonbake.gltf`).

    Parameters
    ----------
    path : str or os.PathLike
        The ``.glb`` file; written whole or not at all.
    low : Mesh, str or os.PathLike
        The low mesh with UVs.
    texture : str, os.PathLike, bytes, Image or (h, w, 3|4) array
        The toon atlas: a PNG or JPEG file (embedded as it is), its bytes, or
        display values (what :func:`shade` returns; encoded as an 8-bit
        sRGB PNG).
    normal_map : str, os.PathLike, bytes, Image, array or None
        An object-space normal map kept in the material's extras (an array
        is encoded as a 16-bit linear PNG).
    material : str
        One of :data:`toonbake.gltf.MATERIALS`.
    up : str
        The mesh's up axis; the scene is turned to glTF's +y.
    name : str or None
        The mesh's name in the file (default: ``path``'s stem).
    **options
        Any other keyword of :func:`toonbake.gltf.glb_bytes`
        (``alpha_mode``, ``alpha_cutoff``, ``double_sided``, ``mtoon``, ...).

    Returns
    -------
    int
        The file's size in bytes.

    Examples
    --------
    >>> import os, tempfile, numpy as np, toonbake
    >>> from toonbake import procedural
    >>> path = os.path.join(tempfile.mkdtemp(), "quad.glb")
    >>> atlas = toonbake.shade(np.tile(np.float32([0.5, 0.5, 1.0, 1.0]), (8, 8, 1)), (0, 0, 1))
    >>> size = toonbake.export_glb(path, procedural.quad(), atlas)
    >>> open(path, "rb").read(4), size == os.path.getsize(path)
    (b'glTF', True)
    """
    from toonbake import __version__, gltf
    from toonbake.outputs import OutputSet

    path = os.fspath(path)
    mesh = _mesh(low)
    data = gltf.glb_bytes(
        mesh,
        _image_bytes(texture, normal_map=False, option="texture"),
        normal_map=None if normal_map is None else _image_bytes(normal_map, normal_map=True, option="normal_map"),
        material=material,
        up=up,
        name=name or os.path.splitext(os.path.basename(path))[0],
        generator=f"toonbake {__version__}",
        **options,
    )
    with OutputSet() as out:
        with open(out.reserve(path), "wb") as fh:
            fh.write(data)
    return len(data)
