"""Billboards: object-space normal maps with alpha of a mesh seen from a
view (the paper's Fig. 7), single views, sheets of views and octahedral
impostor atlases.

Views
    A view is an azimuth AZ and elevation EL in degrees, in the convention of
    the light sweep (../docs/cli.md): with ``F = L(0, 0)`` (front),
    ``R = L(90, 0)`` (right) and ``U`` the up axis,
    ``L(AZ, EL) = cos EL (sin AZ R + cos AZ F) + sin EL U``, i.e.

    * up = y: ``L = (cos E sin a, sin E, cos E cos a)``
    * up = z: ``L = (cos E sin a, -cos E cos a, sin E)``

    and for every up axis of :data:`toonbake.conventions.UP_AXES` with the
    (R, U, F) of its up frame (the conventions' table: e.g. up = -x has
    R = +y, F = +z).

    The camera sits in direction ``L`` from the mesh's centre and looks at it.
    Named views (:data:`NAMED_VIEWS`): front 0,0; right 90,0; back 180,0;
    left 270,0; top 0,90; bottom 0,-90.

Camera
    Orthographic. The *centre* is that of the mesh's bounding sphere, taken
    as the centre of the axis-aligned bounding box of the vertices the faces
    use, with the radius of the farthest such vertex (deterministic, cheap,
    and contains the mesh; see :func:`bounding_sphere`). The frame is square
    and spans the sphere's diameter times ``1 + 2 margin``: the sphere's
    outline sits ``margin`` diameters inside each image edge.

    Image right is the azimuthal tangent ``cos AZ R - sin AZ F`` (horizontal,
    perpendicular to the view) and image up is ``L x right``. Away from the
    poles that is exactly "image right = camera right, image up = the up axis
    projected onto the image plane". At EL = +-90 (top, bottom) the projection
    vanishes and this is its limit as the elevation approaches the pole with
    the azimuth held: the top view is what the front view becomes when the
    camera rises over the object, the bottom view when it dips under it:

    ============  ============  ==========================================
    view          image right   image up
    ============  ============  ==========================================
    top, up=y     +x            -z (the back; the front is at the bottom)
    bottom, up=y  +x            +z (the front is at the top)
    top, up=z     +x            +y (the back; the front, -y, at the bottom)
    bottom, up=z  +x            -y (the front is at the top)
    ============  ============  ==========================================

    which for up=z is Blender's top and bottom view. For every up axis the
    top view has image right R and image up -F, the bottom view R and F. Another azimuth at the
    pole turns the image about the view axis (``--view 90,90``: image right
    = -z for up=y).

Pixels
    Pixel (column i, row j) of a ``size x size`` cell, row 0 at the top
    (:mod:`toonbake.conventions`), has its centre at image-plane coordinates
    ``x = (2 (i + 0.5) / size - 1) h``, ``y = (1 - 2 (j + 0.5) / size) h``
    (h the half extent), along ``right`` and ``up``. Each sample's ray starts
    on the plane ``2 r`` in front of the centre (outside the sphere) and
    runs along ``-L`` through the whole sphere; the nearest hit counts.
    ``samples = K`` casts K rays per pixel at
    :func:`toonbake.raster.sample_offsets` (deterministic).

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

import math
import time
from dataclasses import dataclass, field

import numpy as np

from toonbake.conventions import encode_normals, up_frame
from toonbake.errors import BudgetError, OptionError
from toonbake.meshio import Mesh

#: Frame margin each side, as a fraction of the bounding sphere's diameter.
DEFAULT_MARGIN = 0.02
#: Named views, as (azimuth, elevation) in degrees (../docs/cli.md).
NAMED_VIEWS = {
    "front": (0.0, 0.0),
    "right": (90.0, 0.0),
    "back": (180.0, 0.0),
    "left": (270.0, 0.0),
    "top": (0.0, 90.0),
    "bottom": (0.0, -90.0),
}
#: Background texels: the encoded zero vector, alpha 0.
BACKGROUND = (0.5, 0.5, 0.5, 0.0)
BACK_FACES = ("flip", "keep")
_BLOCK_RAYS = 1 << 18  # rays per block: bounds the temporaries (~300 B a ray)
_BYTES_PER_RAY = 320
_BYTES_PER_PIXEL = 80  # float32 RGBA sheet + the PNG quantisation temporaries (measured ~64 B)


@dataclass(frozen=True)
class View:
    """A view direction: azimuth and elevation in degrees; ``name`` if it
    was given by name."""

    azimuth: float
    elevation: float
    name: str | None = None

    @property
    def label(self) -> str:
        return self.name or f"{self.azimuth:g},{self.elevation:g}"


def _check_angles(azimuth: float, elevation: float, param: str) -> None:
    if not (math.isfinite(azimuth) and math.isfinite(elevation)):
        raise OptionError(param, f"angles must be finite numbers of degrees, not {azimuth:g},{elevation:g}")
    if not -90.0 <= elevation <= 90.0:
        raise OptionError(param, f"elevation {elevation:g} is outside [-90, 90] degrees")


def parse_view(text: str, *, param: str = "view", separator: str = ",") -> View:
    """A view name (:data:`NAMED_VIEWS`) or ``AZ<separator>EL`` in degrees.
    OptionError naming ``param`` otherwise."""
    word = str(text).strip()
    if word.lower() in NAMED_VIEWS:
        az, el = NAMED_VIEWS[word.lower()]
        return View(az, el, word.lower())
    parts = word.split(separator)
    names = ", ".join(NAMED_VIEWS)
    if len(parts) != 2:
        raise OptionError(param, f"{text!r} is neither a view name ({names}) nor AZ{separator}EL in degrees")
    try:
        az, el = (float(p) for p in parts)
    except ValueError:
        raise OptionError(param, f"{text!r} is neither a view name ({names}) nor AZ{separator}EL in degrees") from None
    _check_angles(az, el, param)
    return View(az, el)


def parse_views(text: str, *, param: str = "views") -> list[View]:
    """A comma-separated list of views, each a name or ``AZ:EL``."""
    items = [t for t in str(text).split(",")]
    if not items or any(not t.strip() for t in items):
        raise OptionError(param, f"{text!r} is not a comma-separated list of views (names or AZ:EL)")
    return [parse_view(t, param=param, separator=":") for t in items]


def _sincos(degrees: float) -> tuple[float, float]:
    """(sin, cos) of an angle in degrees, exact at multiples of 90 (named
    views get exact axes, so their pixels are exactly symmetric)."""
    turn = degrees % 360.0
    if turn % 90.0 == 0.0:
        return {0.0: (0.0, 1.0), 90.0: (1.0, 0.0), 180.0: (0.0, -1.0), 270.0: (-1.0, 0.0)}[turn]
    r = math.radians(degrees)
    return math.sin(r), math.cos(r)


def axes(up: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(F, R, U) float64: the front L(0,0), right L(90,0) and up axes of the
    up frame (:mod:`toonbake.conventions`, "Up axes")."""
    right, upv, front = up_frame(up)
    return front, right, upv


def view_direction(azimuth: float, elevation: float, up: str = "y") -> np.ndarray:
    """(3,) float64 unit L(AZ, EL): from the centre towards the camera."""
    front, right, upv = axes(up)
    sa, ca = _sincos(azimuth)
    se, ce = _sincos(elevation)
    return ce * (sa * right + ca * front) + se * upv


def view_basis(azimuth: float, elevation: float, up: str = "y") -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(direction, right, image_up), each (3,) float64 unit: direction points
    from the centre to the camera; (right, image_up, direction) is a
    right-handed orthonormal frame. See the module notes for the poles."""
    front, right_axis, _ = axes(up)
    sa, ca = _sincos(azimuth)
    direction = view_direction(azimuth, elevation, up)
    right = ca * right_axis - sa * front
    return direction, right, np.cross(direction, right)


def view_angles(direction, up: str = "y") -> tuple[float, float]:
    """(azimuth in [0, 360), elevation) in degrees of a direction; azimuth 0
    straight along the up axis."""
    front, right, upv = axes(up)
    d = np.asarray(direction, dtype=np.float64)
    d = d / np.linalg.norm(d)
    x, y = float(d @ right), float(d @ front)
    elevation = math.degrees(math.asin(max(-1.0, min(1.0, float(d @ upv)))))
    if math.hypot(x, y) < 1e-12:
        return 0.0, (90.0 if elevation > 0 else -90.0)
    return math.degrees(math.atan2(x, y)) % 360.0, elevation


def as_view(view, up: str = "y") -> View:
    """A :class:`View` from a View, a name or ``AZ,EL`` string, an
    (azimuth, elevation) pair or a 3-vector direction."""
    if isinstance(view, View):
        return view
    if isinstance(view, str):
        return parse_view(view)
    values = [float(v) for v in np.asarray(view, dtype=np.float64).reshape(-1)]
    if len(values) == 2:
        _check_angles(*values, "view")
        return View(*values)
    if len(values) == 3:
        if not all(map(math.isfinite, values)) or math.hypot(*values) < 1e-12:
            raise OptionError("view", f"{values} has no direction")
        return View(*view_angles(values, up))
    raise OptionError("view", f"{view!r} is not a view name, (azimuth, elevation) or a direction")


def bounding_sphere(vertices: np.ndarray, faces: np.ndarray | None = None) -> tuple[np.ndarray, float]:
    """(centre (3,) float64, radius): the centre of the axis-aligned bounding
    box of the vertices ``faces`` use (all if None) and the distance to the
    farthest of them. Contains the mesh; at most sqrt(3) times the minimal
    sphere's radius, usually within a few percent; deterministic."""
    v = np.asarray(vertices, dtype=np.float64)
    if faces is not None:
        used = np.zeros(len(v), dtype=bool)
        used[np.asarray(faces).reshape(-1)] = True
        v = v[used]
    centre = (v.min(axis=0) + v.max(axis=0)) * 0.5
    radius = float(np.sqrt(np.max(np.sum((v - centre) ** 2, axis=1))))
    return centre, radius


@dataclass(frozen=True)
class Camera:
    """An orthographic camera framing a sphere.

    centre : (3,) float64, the sphere's centre (looked at)
    radius : the sphere's radius; half_extent : half the frame's width (mesh units)
    direction, right, up : (3,) float64 unit (see :func:`view_basis`)
    """

    view: View
    centre: np.ndarray
    radius: float
    half_extent: float
    direction: np.ndarray
    right: np.ndarray
    up: np.ndarray

    def plane_coordinates(self, px: np.ndarray, py: np.ndarray, size: int) -> tuple[np.ndarray, np.ndarray]:
        """Continuous pixel coordinates (x right, y down; broadcastable
        arrays) of a ``size x size`` cell to image-plane coordinates (a, b)
        along right and up, mesh units: u = x / size, v = 1 - y / size
        (:mod:`toonbake.conventions`), a = (2u - 1) h, b = (2v - 1) h."""
        h = self.half_extent
        return (2.0 * np.asarray(px) / size - 1.0) * h, (1.0 - 2.0 * np.asarray(py) / size) * h

    def ray_origins(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """``(..., 3)`` origins, ``2 radius`` in front of the centre, of the
        rays through image-plane points (a, b) (broadcastable); they run
        along ``-direction`` for :attr:`ray_length`."""
        base = self.centre + 2.0 * self.radius * self.direction
        return base + np.asarray(a)[..., None] * self.right + np.asarray(b)[..., None] * self.up

    @property
    def ray_length(self) -> float:
        return 4.0 * self.radius

    def as_dict(self) -> dict:
        return {
            "azimuth": self.view.azimuth,
            "elevation": self.view.elevation,
            "name": self.view.name,
            "direction": _clean(self.direction),
            "right": _clean(self.right),
            "up": _clean(self.up),
        }


def make_camera(view: View, centre: np.ndarray, radius: float, *, up: str = "y", margin: float = DEFAULT_MARGIN) -> Camera:
    """The camera of ``view`` framing the sphere (centre, radius)."""
    if not (math.isfinite(margin) and margin >= 0):
        raise OptionError("margin", f"must be 0 or more, not {margin:g}")
    direction, right, image_up = view_basis(view.azimuth, view.elevation, up)
    return Camera(view, np.asarray(centre, dtype=np.float64), float(radius), float(radius) * (1.0 + 2.0 * margin), direction, right, image_up)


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
    block = min(pixels * samples, max(_BLOCK_RAYS, row * samples)) * _BYTES_PER_RAY
    mesh = faces * (72 + 24 + 12 + 96) + vertices * (24 + 12 + 24)
    return int(pixels * _BYTES_PER_PIXEL + block + mesh)


def check_budget(width: int, height: int, samples: int, *, faces: int, vertices: int, max_memory: int) -> int:
    """BudgetError unless a ``width x height`` render fits ``max_memory`` bytes."""
    need = estimate_bytes(width * height, samples, faces, vertices, row=width)
    if need > max_memory:
        raise BudgetError(
            f"--size: a {width} x {height} billboard with --samples {samples} needs about "
            f"{need / 2**30:.1f} GiB, more than --max-memory {max_memory / 2**30:.1f} GiB"
        )
    return need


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


def _clean(v) -> list[float]:
    """A vector for JSON: no -0.0, no 1e-17 noise from trigonometry."""
    return [float(round(float(x), 15)) + 0.0 for x in np.asarray(v).reshape(-1)]


def _render_cell(out: np.ndarray, camera: Camera, scene, corner_normals: np.ndarray, mesh: Mesh, *, size: int, samples: int, flip: bool, counts: dict) -> None:
    """Render one view into ``out`` (size, size, 4) float32, block of rows by block."""
    from toonbake.bake import hit_normals
    from toonbake.geometry import face_normals
    from toonbake.raster import sample_offsets

    offsets = sample_offsets(samples)  # (K, 2), x right, y down, in [0, 1)
    k = len(offsets)
    rows_per_block = max(1, _BLOCK_RAYS // (size * k))
    columns = np.arange(size, dtype=np.float64)
    direction = np.broadcast_to(-camera.direction, (1, 3))
    for r0 in range(0, size, rows_per_block):
        r1 = min(size, r0 + rows_per_block)
        rows = np.arange(r0, r1, dtype=np.float64)
        # Separable: x varies along columns, y along rows; samples last.
        a, b = camera.plane_coordinates(columns[None, :, None] + offsets[:, 0], rows[:, None, None] + offsets[:, 1], size)
        origins = camera.ray_origins(a, b).reshape(-1, 3)
        hits = scene.intersect(origins, np.broadcast_to(direction, origins.shape), camera.ray_length)
        hit = hits.prim >= 0
        prim = hits.prim[hit]
        normals = hit_normals(corner_normals, prim, hits.u[hit], hits.v[hit])
        # Back-face hit: the geometric normal, turned to the interpolated
        # normal's side, faces away from the camera (see the module notes).
        geometric = face_normals(mesh.vertices, mesh.faces[prim])
        side = np.einsum("ij,ij->i", geometric, normals)
        back = side * (geometric @ camera.direction) < 0
        if flip:
            normals[back] = -normals[back]
        counts["rays"] += len(origins)
        counts["hits"] += int(hit.sum())
        counts["back_face_hits"] += int(back.sum())
        sums = np.zeros((len(origins), 3))
        sums[hit] = normals
        sums = sums.reshape(r1 - r0, size, k, 3).sum(axis=2)
        covered = hit.reshape(r1 - r0, size, k).sum(axis=2)
        length = np.linalg.norm(sums, axis=-1, keepdims=True)
        unit = np.divide(sums, length, out=np.zeros_like(sums), where=length > 0)
        block = out[r0:r1]
        block[..., :3] = encode_normals(unit)
        block[..., 3] = covered / k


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
    """Render ``views`` (anything :func:`as_view` takes) of ``mesh`` into one
    sheet of ``size x size`` cells, ``columns`` per row (default: all in one
    row). Where the mesh has no normals they are computed with
    ``crease_angle`` (as the bake does). See the module notes."""
    from toonbake.bake import high_corner_normals
    from toonbake.rays import RayScene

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
        check_budget(columns * size, rows * size, samples, faces=len(mesh.faces), vertices=len(mesh.vertices), max_memory=max_memory)

    seconds = {}
    t0 = time.perf_counter()
    centre, radius = bounding_sphere(mesh.vertices, mesh.faces)
    cameras = [make_camera(v, centre, radius, up=up, margin=margin) for v in views]
    say("uploading the mesh to Embree")
    scene = RayScene(mesh.vertices, mesh.faces, threads=threads)
    seconds["scene"] = scene.upload_seconds + scene.commit_seconds
    t1 = time.perf_counter()
    corner_normals = high_corner_normals(mesh, crease_angle)
    seconds["normals"] = time.perf_counter() - t1

    pixels = np.empty((rows * size, columns * size, 4), dtype=np.float32)
    pixels[...] = BACKGROUND
    counts = {"rays": 0, "hits": 0, "back_face_hits": 0}
    t1 = time.perf_counter()
    sheet = Sheet(pixels, size, columns, rows, cameras, stats={}, seconds=seconds)
    for k, camera in enumerate(cameras):
        say(f"casting rays for view {k + 1} of {len(cameras)} ({camera.view.label})")
        _render_cell(sheet.cell(k), camera, scene, corner_normals, mesh, size=size, samples=samples, flip=back_faces == "flip", counts=counts)
    seconds["rays"] = time.perf_counter() - t1
    seconds["total"] = time.perf_counter() - t0

    alpha = pixels[..., 3]
    sheet.stats.update(
        {
            "faces": int(len(mesh.faces)),
            "vertices": int(len(mesh.vertices)),
            "normals": "file" if mesh.normals is not None else f"computed (crease angle {crease_angle:g} deg)",
            "bounding_sphere": {"centre": _clean(centre), "radius": radius, "method": "bounding-box centre, farthest vertex"},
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
    """One view of ``mesh``: ``(size, size, 4)`` float32, RGB = (N + 1) / 2
    (object space), A = coverage. ``view``: a :class:`View`, a name,
    ``"AZ,EL"``, an (azimuth, elevation) pair or a direction towards the
    camera."""
    sheet = render_sheet(mesh, [view], size=size, up=up, margin=margin, samples=samples, back_faces=back_faces, crease_angle=crease_angle, threads=threads)
    return sheet.pixels


# toonbake.billboard(...) calls toonbake.api.billboard (see toonbake/__init__.py, "Public API").
__import__("toonbake")._callable_stage(__name__)
