"""Billboards: object-space normal maps with alpha of a mesh seen from a
view (the paper's Fig. 7), single views, sheets of views and octahedral
impostor atlases.

Views and camera
    Views (names or AZ,EL in the sweep's convention), the framing sphere and
    the orthographic frame of each view are :mod:`toonbake.camera`'s: the
    camera sits in direction ``L(AZ, EL)`` from the centre of the mesh's
    bounding sphere (:func:`toonbake.camera.bounding_sphere`), the frame is
    square and spans the sphere's diameter times ``1 + 2 margin``; image
    right and up are as tabled there (top and bottom views included).

Pixels
    Each cell is a :class:`toonbake.camera.Cell`: pixel (column i, row j) of
    a ``size x size`` cell, row 0 at the top, has its centre at image-plane
    coordinates ``x = (2 (i + 0.5) / size - 1) h``,
    ``y = (1 - 2 (j + 0.5) / size) h`` (h the half extent) along right and
    up. :func:`toonbake.camera.trace_blocks` casts ``samples = K`` rays per
    pixel; the nearest hit counts.

Values
    RGB = (N + 1) / 2 of the normalised mean of the covered samples' normals
    (the mesh's own normals interpolated at the hits, exactly as the bake
    does, in the mesh file's axes: object space, so ``shade --light`` means
    the same for a billboard and an atlas); A = the fraction of samples that
    hit (coverage). Background texels hold :data:`BACKGROUND`: the encoded
    zero vector (0.5 grey, "no normal") with alpha 0, one colour across the
    whole sheet, which is what ``shade`` recognises as a billboard's cleared
    background even without the ``toonbake:kind = billboard`` attribute, and
    what it outlines as the silhouette.

Back faces
    Embree hits both sides of a triangle. On an open mesh (a scan with holes,
    a cup) a ray can meet the *inside* of the surface, whose normal points
    away from the camera. ``back_faces="flip"`` (the default) stores the
    normal of the side that is seen (as a renderer's two-sided lighting
    shades it), so the inside of a cup is lit like the inside of a cup;
    ``"keep"`` stores the mesh's normal as it is. A hit is a back-face hit
    when the camera is on the side of the triangle its interpolated normal
    points away from (the triangle's geometric normal, oriented by the
    interpolated one, faces away from the camera): smooth normals that lean
    away near a silhouette are not flipped.

Sheets
    :func:`render_sheet` renders several views into one image of
    ``rows x columns`` cells of ``size x size`` pixels, cell ``k`` at column
    ``k % columns``, row ``k // columns`` (row 0 at the top); a list of
    views is one row, left to right in the order given.

Octahedral impostors
    :func:`octahedral_views` gives the ``n x n`` views of a full-sphere
    octahedral impostor atlas (as game engines use; the grid of Brucks'
    impostor baker): cell (column c, row r) shows the view through
    octahedral coordinates ``p = 2 c / (n - 1) - 1``, ``q = 1 - 2 r / (n - 1)``
    (grid points, corners included, so the poles are exact views and for odd
    n the front, right, back and left views are too; n >= 3). The map is
    ``(p, q, 1 - |p| - |q|)`` in the frame (R, -F, U): the inner diamond is
    the upper hemisphere seen from above as in the top view (centre = top,
    bottom-centre edge = front, right edge = right, top edge = back, left
    edge = left), the four corner triangles fold onto the lower hemisphere
    (all four corners = bottom). Cells on the square's border are mirrored
    in pairs across each edge's midpoint (the octahedral seam), as usual.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np

from toonbake.camera import (  # noqa: F401 (the views, re-exported under billboard's names)
    DEFAULT_MARGIN,
    NAMED_VIEWS,
    Frame,
    MeshScene,
    View,
    _clean,
    as_view,
    axes,
    block_bytes,
    bounding_sphere,
    check_budget as _check_budget,
    make_frame,
    parse_view,
    parse_views,
    trace_blocks,
    view_angles,
    view_basis,
    view_direction,
)
from toonbake.conventions import NO_NORMAL, encode_normals
from toonbake.errors import OptionError
from toonbake.geometry import face_normals, interpolate_normals
from toonbake.meshio import Mesh

#: Background texels: the encoded zero vector, alpha 0.
BACKGROUND = NO_NORMAL
BACK_FACES = ("flip", "keep")
_BYTES_PER_RAY = 320
_BYTES_PER_PIXEL = 80  # float32 RGBA sheet + the PNG quantisation temporaries (measured ~64 B)

# A billboard's cameras are orthographic frames (kept here under the names
# billboard callers know).
Camera = Frame
make_camera = make_frame


def octahedral_direction(p, q) -> np.ndarray:
    """Octahedral coordinates ``(p, q)`` in [-1, 1]^2 to ``(..., 3)`` unit
    directions in the local frame (x along R, y along -F, z = up): the inner
    diamond is the upper hemisphere, the corners fold onto the lower one."""
    p, q = np.broadcast_arrays(np.asarray(p, dtype=np.float64), np.asarray(q, dtype=np.float64))
    z = 1.0 - np.abs(p) - np.abs(q)
    lower = z < 0
    # signNotZero: a fold at p = 0 or q = 0 stays on the positive side.
    sp, sq = np.where(p >= 0, 1.0, -1.0), np.where(q >= 0, 1.0, -1.0)
    x = np.where(lower, (1.0 - np.abs(q)) * sp, p)
    y = np.where(lower, (1.0 - np.abs(p)) * sq, q)
    d = np.stack([x, y, z], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def octahedral_coordinates(direction) -> np.ndarray:
    """Inverse of :func:`octahedral_direction`: local ``(..., 3)`` to ``(..., 2)``."""
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.sum(np.abs(d), axis=-1, keepdims=True)
    x, y, z = d[..., 0], d[..., 1], d[..., 2]
    sx, sy = np.where(x >= 0, 1.0, -1.0), np.where(y >= 0, 1.0, -1.0)
    p = np.where(z < 0, (1.0 - np.abs(y)) * sx, x)
    q = np.where(z < 0, (1.0 - np.abs(x)) * sy, y)
    return np.stack([p, q], axis=-1)


@dataclass(frozen=True)
class OctahedralCell:
    """One cell of an octahedral atlas: grid position, octahedral
    coordinates (p, q), world direction (3,) and the view rendered."""

    column: int
    row: int
    p: float
    q: float
    direction: np.ndarray
    view: View


def octahedral_views(n: int, up: str = "y") -> list[OctahedralCell]:
    """The ``n x n`` cells of a full octahedral impostor atlas, row by row
    from the top (module notes)."""
    if not isinstance(n, (int, np.integer)) or n < 3:
        # 2 x 2 would be four copies of the bottom view (the corners).
        raise OptionError("octahedral", f"needs a grid of at least 3 x 3 views, not {n}")
    front, right, upv = axes(up)
    frame = np.stack([right, -front, upv])  # local x, y, z in world axes
    g = 2.0 * np.arange(n) / (n - 1) - 1.0
    cells = []
    for row in range(n):
        for column in range(n):
            p, q = float(g[column]), float(-g[row])
            direction = octahedral_direction(p, q) @ frame
            view = View(*view_angles(direction, up))
            # Exact pole and axis views where the grid has them.
            for name, (az, el) in NAMED_VIEWS.items():
                if np.allclose(direction, view_direction(az, el, up), atol=1e-12):
                    view = View(az, el, name)
            cells.append(OctahedralCell(column, row, p, q, direction, view))
    return cells


def estimate_bytes(pixels: int, samples: int, faces: int, vertices: int, *, row: int | None = None) -> int:
    """Upper estimate of a render's peak memory, before allocating any of it.
    ``row``: pixels in a row of a cell (a block holds at least one row)."""
    row = pixels if row is None else row
    block = block_bytes(pixels, row, samples, _BYTES_PER_RAY)
    mesh = faces * (72 + 24 + 12 + 96) + vertices * (24 + 12 + 24)
    return int(pixels * _BYTES_PER_PIXEL + block + mesh)


def check_budget(width: int, height: int, samples: int, *, faces: int, vertices: int, max_memory: int) -> int:
    """BudgetError unless a ``width x height`` render fits ``max_memory`` bytes."""
    need = estimate_bytes(width * height, samples, faces, vertices, row=width)
    return _check_budget(need, max_memory, what="billboard", width=width, height=height, samples=samples)


@dataclass(frozen=True)
class Sheet:
    """A rendered sheet of views.

    pixels : (rows * size, columns * size, 4) float32, RGB = (N + 1) / 2, A = coverage
    cameras : one :class:`Camera` per cell, row by row from the top
    """

    pixels: np.ndarray
    size: int
    columns: int
    rows: int
    cameras: list
    stats: dict
    seconds: dict = field(default_factory=dict)

    def cell(self, k: int) -> np.ndarray:
        """(size, size, 4) view of cell ``k``'s pixels."""
        r, c = divmod(k, self.columns)
        s = self.size
        return self.pixels[r * s : (r + 1) * s, c * s : (c + 1) * s]


def back_faces_of(mesh: Mesh, prim: np.ndarray, normals: np.ndarray, direction: np.ndarray) -> np.ndarray:
    """(N,) bool: the back-face hits (module notes) among hits on triangles
    ``prim`` (N,) with interpolated ``normals`` (N, 3), seen from
    ``direction`` (3,) (towards the camera): the geometric normal, turned to
    the interpolated normal's side, faces away from the camera."""
    geometric = face_normals(mesh.vertices, mesh.faces[prim])
    side = np.einsum("ij,ij->i", geometric, normals)
    return side * (geometric @ direction) < 0


def _render_cell(
    out: np.ndarray, frame: Frame, scene: MeshScene, *, size: int, samples: int, flip: bool, counts: dict
) -> None:
    """Render one view into ``out`` (size, size, 4) float32: trace, then the
    normals at the hits, then the back-face rule, block of rows by block."""
    for r0, r1, surface in trace_blocks(scene, frame.cell(size), samples=samples):
        hit = surface.hit  # (rows, size, K)
        prim = surface.prim[hit]
        normals = interpolate_normals(scene.corner_normals, prim, (surface.u[hit], surface.v[hit]))
        back = back_faces_of(scene.mesh, prim, normals, frame.direction)
        if flip:
            normals[back] = -normals[back]
        counts["rays"] += hit.size
        counts["hits"] += int(hit.sum())
        counts["back_face_hits"] += int(back.sum())
        sums = np.zeros(hit.shape + (3,))
        sums[hit] = normals
        sums = sums.sum(axis=2)
        covered = hit.sum(axis=2)
        length = np.linalg.norm(sums, axis=-1, keepdims=True)
        unit = np.divide(sums, length, out=np.zeros_like(sums), where=length > 0)
        block = out[r0:r1]
        block[..., :3] = encode_normals(unit)
        block[..., 3] = covered / surface.samples


def render_sheet(
    mesh: Mesh,
    views,
    *,
    size: int,
    columns: int | None = None,
    up: str = "y",
    margin: float = DEFAULT_MARGIN,
    samples: int = 1,
    back_faces: str = "flip",
    crease_angle: float = 60.0,
    threads: int | None = None,
    max_memory: int | None = None,
    progress=None,
) -> Sheet:
    """Render several views of a mesh into one sheet of billboards.

    Each view is traced (:func:`toonbake.camera.trace_blocks`), the mesh's
    normals are interpolated at the hits, then the back-face rule applies
    (module notes).

    Parameters
    ----------
    mesh : Mesh
        The mesh; where it has no normals they are computed with
        ``crease_angle`` degrees (as the bake does).
    views : sequence
        Anything :func:`toonbake.camera.as_view` takes: :class:`View`,
        names, ``"AZ,EL"``, (azimuth, elevation) pairs or directions.
    size : int
        Width and height of each cell, pixels.
    columns : int, optional
        Cells per row (default: all in one row).
    up : str
        The mesh's up axis (:data:`toonbake.conventions.UP_AXES`).
    margin : float
        Frame margin each side, as a fraction of the bounding sphere's diameter.
    samples : int
        Rays per pixel (fractional alpha at the silhouette).
    back_faces : {"flip", "keep"}
        Store the normal of the side seen, or the mesh's own.
    crease_angle : float
        Degrees, for computed normals.
    threads : int, optional
        Ray-casting threads (default: the CPUs available).
    max_memory : int, optional
        BudgetError before anything is allocated if the render would need
        more bytes than this.
    progress : callable, optional
        ``progress(stage)`` with a line of text per stage.

    Returns
    -------
    Sheet
        ``pixels`` ``(rows * size, columns * size, 4)`` float32, RGB =
        (N + 1) / 2 of object-space normals, A = coverage; one camera per
        cell; stats.

    Examples
    --------
    >>> from toonbake.procedural import icosphere
    >>> sheet = render_sheet(icosphere(3), ["front", "right", "top"], size=16, samples=4)
    >>> sheet.pixels.shape, sheet.columns, sheet.rows
    ((16, 48, 4), 3, 1)
    >>> [camera.view.label for camera in sheet.cameras]
    ['front', 'right', 'top']
    >>> sheet.stats["rays"]["back_face_hits"]  # a closed sphere shows no inside
    0
    """
    say = progress or (lambda stage: None)
    axes(up)
    views = [as_view(v, up) for v in views]
    if not views:
        raise OptionError("view", "no view to render")
    if not isinstance(size, (int, np.integer)) or size < 1:
        raise OptionError("size", f"must be 1 or more pixels, not {size}")
    if not isinstance(samples, (int, np.integer)) or samples < 1:
        raise OptionError("samples", f"must be 1 or more, not {samples}")
    if back_faces not in BACK_FACES:
        raise OptionError("back_faces", f"{back_faces!r} is not one of {', '.join(BACK_FACES)}")
    columns = len(views) if columns is None else int(columns)
    if columns < 1:
        raise OptionError("columns", f"must be 1 or more, not {columns}")
    rows = -(-len(views) // columns)
    if max_memory is not None:
        check_budget(
            columns * size,
            rows * size,
            samples,
            faces=len(mesh.faces),
            vertices=len(mesh.vertices),
            max_memory=max_memory,
        )

    seconds = {}
    t0 = time.perf_counter()
    centre, radius = bounding_sphere(mesh.vertices, mesh.faces)
    cameras = [make_camera(v, centre, radius, up=up, margin=margin) for v in views]
    say("uploading the mesh to Embree")
    scene = MeshScene(mesh, crease_angle=crease_angle, threads=threads)
    seconds["scene"] = scene.rays.upload_seconds + scene.rays.commit_seconds
    seconds["normals"] = scene.normals_seconds

    pixels = np.empty((rows * size, columns * size, 4), dtype=np.float32)
    pixels[...] = BACKGROUND
    counts = {"rays": 0, "hits": 0, "back_face_hits": 0}
    t1 = time.perf_counter()
    sheet = Sheet(pixels, size, columns, rows, cameras, stats={}, seconds=seconds)
    for k, camera in enumerate(cameras):
        say(f"casting rays for view {k + 1} of {len(cameras)} ({camera.view.label})")
        _render_cell(sheet.cell(k), camera, scene, size=size, samples=samples, flip=back_faces == "flip", counts=counts)
    seconds["rays"] = time.perf_counter() - t1
    seconds["total"] = time.perf_counter() - t0

    alpha = pixels[..., 3]
    sheet.stats.update(
        {
            "faces": int(len(mesh.faces)),
            "vertices": int(len(mesh.vertices)),
            "normals": scene.normals_source,
            "bounding_sphere": {
                "centre": _clean(centre),
                "radius": radius,
                "method": "bounding-box centre, farthest vertex",
            },
            "half_extent": cameras[0].half_extent,
            "rays": counts,
            "pixels": {
                "total": int(alpha.size),
                "covered": int((alpha > 0).sum()),
                "full": int((alpha >= 1).sum()),
                "partial": int(((alpha > 0) & (alpha < 1)).sum()),
            },
        }
    )
    return sheet


def render(
    mesh: Mesh,
    view="front",
    *,
    size: int,
    up: str = "y",
    margin: float = DEFAULT_MARGIN,
    samples: int = 1,
    back_faces: str = "flip",
    crease_angle: float = 60.0,
    threads: int | None = None,
) -> np.ndarray:
    """One view of a mesh as a billboard: its object-space normals with alpha.

    Parameters
    ----------
    mesh : Mesh
        The mesh (normals computed with ``crease_angle`` where it has none).
    view : View, str, pair or direction
        A :class:`View`, a name, ``"AZ,EL"``, an (azimuth, elevation) pair or
        a 3-vector towards the camera.
    size : int
        Width and height, pixels.
    up, margin, samples, back_faces, crease_angle, threads
        As for :func:`render_sheet`.

    Returns
    -------
    (size, size, 4) float32
        RGB = (N + 1) / 2 (object space), A = coverage; background
        :data:`BACKGROUND`.

    Examples
    --------
    The front of a unit sphere faces the camera: its centre pixel holds
    N = (0, 0, 1), encoded (0.5, 0.5, 1), and a corner is background.

    >>> from toonbake.procedural import icosphere
    >>> image = render(icosphere(4), "front", size=9)
    >>> image.shape, image.dtype
    ((9, 9, 4), dtype('float32'))
    >>> np.round(image[4, 4], 2)
    array([0.5, 0.5, 1. , 1. ], dtype=float32)
    >>> image[0, 0].tolist()
    [0.5, 0.5, 0.5, 0.0]
    """
    sheet = render_sheet(
        mesh,
        [view],
        size=size,
        up=up,
        margin=margin,
        samples=samples,
        back_faces=back_faces,
        crease_angle=crease_angle,
        threads=threads,
    )
    return sheet.pixels


# toonbake.billboard(...) calls toonbake.api.billboard (see toonbake/__init__.py, "Public API").
__import__("toonbake")._callable_stage(__name__)
