"""Views, cameras and primary rays: what billboards, previews and the viewer
see of a mesh.

Views
    A view is an azimuth AZ and elevation EL in degrees, in the convention of
    the light sweep (../docs/cli.md): with ``F = L(0, 0)`` (front),
    ``R = L(90, 0)`` (right) and ``U`` the up axis,
    ``L(AZ, EL) = cos EL (sin AZ R + cos AZ F) + sin EL U``, i.e.

    * up = y: ``L = (cos E sin a, sin E, cos E cos a)``
    * up = z: ``L = (cos E sin a, -cos E cos a, sin E)``

    and for every up axis of :data:`toonbake.conventions.UP_AXES` with the
    (R, U, F) of its up frame (the conventions' table: e.g. up = -x has
    R = +y, F = +z). :func:`view_direction` is that formula, the one place it
    is written (the sweep's lights use it too).

    The camera sits in direction ``L`` from the centre of the framing sphere
    and looks at it. Named views (:data:`NAMED_VIEWS`): front 0,0; right
    90,0; back 180,0; left 270,0; top 0,90; bottom 0,-90.

Framing sphere
    The *centre* is that of the axis-aligned bounding box of the vertices
    the faces use, with the radius of the farthest such vertex
    (:func:`bounding_sphere`: deterministic, cheap, and contains the mesh).
    :func:`framing_sphere` takes it over several meshes (a low mesh and the
    high mesh it is compared with share one frame).

Frame (:class:`Frame`)
    The orthonormal basis of a view around a sphere, framing it with
    ``half_extent = radius (1 + 2 margin)``: the sphere's outline sits
    ``margin`` diameters inside each image edge. Image right is the
    azimuthal tangent ``cos AZ R - sin AZ F`` (horizontal, perpendicular to
    the view) and image up is ``L x right``. Away from the poles that is
    exactly "image right = camera right, image up = the up axis projected
    onto the image plane". At EL = +-90 (top, bottom) the projection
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
    top view has image right R and image up -F, the bottom view R and F.
    Another azimuth at the pole turns the image about the view axis
    (``--view 90,90``: image right = -z for up=y).

Cameras
    Two kinds of pixels over a frame, each with the ray formula its outputs
    were made with (the two differ in the last bits, so both are kept):

    * :class:`Cell` — a ``size x size`` orthographic cell (billboards):
      pixel centre (column i, row j) at image-plane coordinates
      ``x = (2 (i + 0.5) / size - 1) h``, ``y = (1 - 2 (j + 0.5) / size) h``
      (h the half extent) along right and up;
    * :class:`Camera` — a ``W x H`` image, orthographic or perspective
      (previews, the viewer): the frame spans the *shorter* side, pixels are
      square. ``perspective`` puts the eye at distance ``D = h / sin(fov / 2)``
      so that the sphere's silhouette touches the shorter sides too; ``fov``
      is the full angle across the shorter side.

    Orthographic rays start on the plane ``2 r`` in front of the centre
    (outside the sphere) and run along ``-L`` for ``4 r``; perspective rays
    start at the eye and run ``D + r``. Rows are top-down
    (:mod:`toonbake.conventions`).

Tracing (:func:`trace`)
    Every pixel sample's nearest hit, through :class:`toonbake.rays.RayScene`
    (the one Embree module), block of rows by block (at most
    :data:`BLOCK_RAYS` rays at once, which bounds the ray temporaries).
    ``samples = K`` casts K rays per pixel at
    :func:`toonbake.raster.sample_offsets` (deterministic). The result is a
    :class:`Surface`: triangle, barycentrics and depth per pixel sample.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from toonbake.conventions import from_up_frame, up_frame
from toonbake.errors import BudgetError, MeshError, OptionError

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
PROJECTIONS = ("orthographic", "perspective")
#: Full field of view across the shorter image side, degrees.
DEFAULT_FOV = 35.0
#: Rays per traced block: bounds the per-ray temporaries of a render.
BLOCK_RAYS = 1 << 18


# -- views -------------------------------------------------------------------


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


def _sincos(degrees: float, snap: bool = True) -> tuple[float, float]:
    """(sin, cos) of an angle in degrees. ``snap``: exact at multiples of 90
    (named views get exact axes, so their pixels are exactly symmetric)."""
    if snap:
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


def view_direction(azimuth: float, elevation: float, up: str = "y", *, snap: bool = True) -> np.ndarray:
    """(3,) float64 unit ``L(AZ, EL)`` (module notes): from the centre
    towards the camera, or towards a light.

    ``snap``: sines and cosines exact at multiples of 90 degrees (views:
    exact axes); False takes them plainly from the radians (the sweep's
    lights, whose recorded directions are those values)."""
    sa, ca = _sincos(azimuth, snap)
    se, ce = _sincos(elevation, snap)
    # The y-up formula's components placed and signed exactly for ``up``.
    return np.array(from_up_frame((ce * sa, se, ce * ca), up))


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


# -- framing -----------------------------------------------------------------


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


def framing_sphere(*meshes) -> tuple[np.ndarray, float]:
    """The :func:`bounding_sphere` of every vertex the meshes' faces use:
    one frame for a low mesh and the high mesh it is compared with."""
    used = []
    for mesh in meshes:
        mask = np.zeros(len(mesh.vertices), dtype=bool)
        mask[mesh.faces.reshape(-1)] = True
        used.append(mesh.vertices[mask])
    return bounding_sphere(np.concatenate(used))


def _clean(v) -> list[float]:
    """A vector for JSON: no -0.0, no 1e-17 noise from trigonometry."""
    return [float(round(float(x), 15)) + 0.0 for x in np.asarray(v).reshape(-1)]


@dataclass(frozen=True)
class Frame:
    """A view's orthographic frame of a sphere (module notes, "Frame").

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

    def cell(self, size: int) -> Cell:
        """This frame as a ``size x size`` orthographic cell."""
        return Cell(self, int(size))

    def as_dict(self) -> dict:
        return {
            "azimuth": self.view.azimuth,
            "elevation": self.view.elevation,
            "name": self.view.name,
            "direction": _clean(self.direction),
            "right": _clean(self.right),
            "up": _clean(self.up),
        }


def check_margin(margin: float) -> None:
    if not (math.isfinite(margin) and margin >= 0):
        raise OptionError("margin", f"must be 0 or more, not {margin:g}")


def make_frame(
    view: View, centre: np.ndarray, radius: float, *, up: str = "y", margin: float = DEFAULT_MARGIN
) -> Frame:
    """The frame of ``view`` around the sphere (centre, radius)."""
    check_margin(margin)
    direction, right, image_up = view_basis(view.azimuth, view.elevation, up)
    return Frame(
        view,
        np.asarray(centre, dtype=np.float64),
        float(radius),
        float(radius) * (1.0 + 2.0 * margin),
        direction,
        right,
        image_up,
    )


# -- cameras -----------------------------------------------------------------


@dataclass(frozen=True)
class Cell:
    """A ``size x size`` orthographic cell of a :class:`Frame` (a
    billboard's view): its rays for :func:`trace`."""

    frame: Frame
    size: int

    @property
    def width(self) -> int:
        return self.size

    @property
    def height(self) -> int:
        return self.size

    def rays(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(origins (N, 3), unit directions (N, 3), tfar)`` of the rays
        through continuous pixel coordinates ``xy`` ``(..., 2)`` (x right,
        y down)."""
        frame = self.frame
        a, b = frame.plane_coordinates(xy[..., 0], xy[..., 1], self.size)
        origins = frame.ray_origins(a, b).reshape(-1, 3)
        return origins, np.broadcast_to(-frame.direction, origins.shape), frame.ray_length


def check_projection(projection: str, fov: float) -> None:
    if projection not in PROJECTIONS:
        raise OptionError("projection", f"{projection!r} is not one of {', '.join(PROJECTIONS)}")
    if not (math.isfinite(fov) and 0.0 < fov < 180.0):
        raise OptionError("fov", f"must be between 0 and 180 degrees, not {fov:g}")


@dataclass(frozen=True)
class Camera:
    """An orbit camera looking at the framing sphere's centre: a
    ``width x height`` image, orthographic or perspective (module notes).

    ``frame`` is the view's :class:`Frame` (centre, radius, basis,
    ``half_extent`` = the framed radius); ``fov`` in degrees (perspective
    only). ``eye`` (3,) is the perspective eye (None for orthographic).
    """

    frame: Frame
    width: int
    height: int
    projection: str = "orthographic"
    fov: float = DEFAULT_FOV

    @property
    def view(self) -> View:
        return self.frame.view

    @property
    def distance(self) -> float:
        """Eye distance from the centre (perspective)."""
        return self.frame.half_extent / math.sin(math.radians(self.fov) / 2.0)

    @property
    def eye(self) -> np.ndarray | None:
        if self.projection != "perspective":
            return None
        return self.frame.centre + self.distance * self.frame.direction

    def plane(self, xy: np.ndarray) -> np.ndarray:
        """Continuous pixel coordinates ``(..., 2)`` (x right, y down) to
        image-plane coordinates ``(..., 2)`` along (right, up): mesh units
        for orthographic, tangents of the angle off axis for perspective.
        The shorter image side spans ``[-1, 1]`` times the half extent."""
        xy = np.asarray(xy, dtype=np.float64)
        half = 0.5 * min(self.width, self.height)
        scale = self.frame.half_extent if self.projection == "orthographic" else math.tan(math.radians(self.fov) / 2.0)
        out = np.empty(xy.shape, dtype=np.float64)
        out[..., 0] = (xy[..., 0] - 0.5 * self.width) * (scale / half)
        out[..., 1] = (0.5 * self.height - xy[..., 1]) * (scale / half)
        return out

    def rays(self, xy: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """``(origins (N, 3), unit directions (N, 3), tfar)`` of the rays
        through pixel coordinates ``xy`` ``(..., 2)``; the nearest hit within
        ``tfar`` of the origin is what the pixel sees."""
        plane = self.plane(xy).reshape(-1, 2)
        frame = self.frame
        if self.projection == "orthographic":
            origins = frame.ray_origins(plane[:, 0], plane[:, 1])
            directions = np.broadcast_to(-frame.direction, origins.shape)
            return origins, directions, frame.ray_length
        d = -frame.direction + plane[:, :1] * frame.right + plane[:, 1:2] * frame.up
        d /= np.linalg.norm(d, axis=1, keepdims=True)
        origins = np.broadcast_to(self.eye, d.shape)
        return origins, d, self.distance + frame.radius

    def project(self, points: np.ndarray) -> np.ndarray:
        """Object-space points ``(N, 3)`` to continuous pixel coordinates
        ``(N, 2)`` (x right, y down): the inverse of :meth:`plane`."""
        frame = self.frame
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.projection == "orthographic":
            rel = points - frame.centre
            plane, scale = np.stack([rel @ frame.right, rel @ frame.up], axis=1), frame.half_extent
        else:
            rel = points - self.eye
            plane = np.stack([rel @ frame.right, rel @ frame.up], axis=1) / -(rel @ frame.direction)[:, None]
            scale = math.tan(math.radians(self.fov) / 2.0)
        half = 0.5 * min(self.width, self.height)
        return np.stack(
            [plane[:, 0] * (half / scale) + 0.5 * self.width, 0.5 * self.height - plane[:, 1] * (half / scale)], axis=1
        )

    def rays_to(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(origins (N, 3), unit directions (N, 3), distances (N,))`` of the
        camera's rays that reach object-space ``points`` (N, 3)."""
        frame = self.frame
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.projection == "orthographic":
            rel = points - frame.centre
            origins = frame.ray_origins(rel @ frame.right, rel @ frame.up)
            return origins, np.broadcast_to(-frame.direction, origins.shape), (origins - points) @ frame.direction
        d = points - self.eye
        t = np.linalg.norm(d, axis=1)
        return np.broadcast_to(self.eye, d.shape), d / t[:, None], t

    def view_vectors(self, points: np.ndarray) -> np.ndarray:
        """The unit vectors from object-space ``points`` ``(N, 3)`` towards
        the camera: ``(N, 3)`` float32 (orthographic: the camera's
        direction; perspective: normalize(eye - point))."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        if self.projection != "perspective":
            return np.broadcast_to(np.asarray(self.frame.direction, np.float32), points.shape).copy()
        return unit(self.eye - points)

    def to_object(self, vector) -> np.ndarray:
        """A vector given in the camera's frame (x right, y up, z towards
        the camera) in object space."""
        x, y, z = np.asarray(vector, dtype=np.float64).reshape(3)
        return x * self.frame.right + y * self.frame.up + z * self.frame.direction

    def as_dict(self) -> dict:
        d = self.frame.as_dict()
        d.update({"projection": self.projection, "width": self.width, "height": self.height})
        if self.projection == "perspective":
            d["fov"] = self.fov
            d["eye"] = [float(round(float(x), 15)) + 0.0 for x in self.eye]
            d["distance"] = self.distance
        else:
            d["half_extent"] = self.frame.half_extent
        return d


def make_camera(
    view,
    sphere: tuple[np.ndarray, float],
    *,
    width: int,
    height: int,
    up: str = "y",
    projection: str = "orthographic",
    fov: float = DEFAULT_FOV,
    margin: float = DEFAULT_MARGIN,
) -> Camera:
    """The camera of ``view`` (anything :func:`as_view` takes) framing
    ``sphere`` = (centre, radius) in a ``width x height`` image."""
    check_projection(projection, fov)
    if width < 1 or height < 1:
        raise OptionError("size", f"must be 1 or more pixels each way, not {width}x{height}")
    axes(up)
    centre, radius = sphere
    frame = make_frame(as_view(view, up), centre, radius, up=up, margin=margin)
    return Camera(frame, int(width), int(height), projection, float(fov))


# -- budgets -----------------------------------------------------------------


def block_bytes(pixels: int, row: int, samples: int, bytes_per_ray: int) -> int:
    """The ray temporaries of one traced block: at most :data:`BLOCK_RAYS`
    rays, but at least one row of ``row`` pixels (a block holds whole rows),
    and never more than the whole image."""
    return min(pixels * samples, max(BLOCK_RAYS, row * samples)) * bytes_per_ray


def check_budget(need: int, max_memory: int, *, what: str, width: int, height: int, samples: int) -> int:
    """BudgetError unless ``need`` bytes (a render's estimate) fit
    ``max_memory``; ``what`` names the render (``"billboard"``)."""
    if need > max_memory:
        raise BudgetError(
            f"--size: a {width} x {height} {what} with --samples {samples} needs about "
            f"{need / 2**30:.1f} GiB, more than --max-memory {max_memory / 2**30:.1f} GiB"
        )
    return need


# -- tracing -----------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Surface:
    """What the primary rays of one view hit: per pixel sample.

    prim : (H, W, K) int64 triangle, -1 where the ray missed
    u, v : (H, W, K) float32 barycentrics (point = (1-u-v) p0 + u p1 + v p2), 0 on a miss
    t : (H, W, K) distance along the ray (:attr:`depth`), inf on a miss
    mesh : the mesh traced, when known (for :meth:`points`)
    """

    prim: np.ndarray
    u: np.ndarray
    v: np.ndarray
    t: np.ndarray
    mesh: object = field(default=None, repr=False)

    @property
    def hit(self) -> np.ndarray:
        """(H, W, K) bool: the samples that hit."""
        return self.prim >= 0

    @property
    def depth(self) -> np.ndarray:
        return self.t

    @property
    def barycentrics(self) -> np.ndarray:
        """(H, W, K, 3) float32 ``(1 - u - v, u, v)``, zero on a miss."""
        return np.where(self.hit[..., None], np.stack([1.0 - self.u - self.v, self.u, self.v], axis=-1), 0).astype(
            np.float32
        )

    @property
    def samples(self) -> int:
        return self.prim.shape[2]

    @property
    def coverage(self) -> np.ndarray:
        """(H, W) float32 fraction of each pixel's samples that hit."""
        return (self.hit.sum(axis=2) / np.float32(self.samples)).astype(np.float32)

    def sample(self, k: int) -> Surface:
        """Sample k of every pixel: a one-sample surface (a sample image)."""
        return Surface(*(a[:, :, k : k + 1] for a in (self.prim, self.u, self.v, self.t)), mesh=self.mesh)

    def interpolate(self, corner_values: np.ndarray) -> np.ndarray:
        """Per-corner values ``(F, 3, C)`` interpolated at every hit
        (:func:`toonbake.geometry.interpolate`, in float64):
        ``(H, W, K, C)`` float64, zero where the ray missed."""
        from toonbake.geometry import interpolate

        corner_values = np.asarray(corner_values)
        out = np.zeros(self.prim.shape + corner_values.shape[2:], dtype=np.float64)
        hit = self.hit
        out[hit] = interpolate(corner_values, self.prim[hit], (self.u[hit], self.v[hit]), dtype=np.float64)
        return out

    def points(self) -> np.ndarray:
        """(H, W, K, 3) float64 hit points (zero on a miss)."""
        if self.mesh is None:
            raise ValueError("the surface does not know its mesh: trace a Mesh or a MeshScene")
        return self.interpolate(self.mesh.corners)


class MeshScene:
    """A mesh uploaded to Embree once, traced from many cameras.

    ``corner_normals`` (F, 3, 3) float32 are its normals per corner: the
    file's, else computed with ``crease_angle`` (as the bake does);
    ``normals_seconds`` what that took."""

    def __init__(self, mesh, *, crease_angle: float = 60.0, threads: int | None = None):
        from toonbake.geometry import shading_normals
        from toonbake.rays import RayScene

        self.mesh = mesh
        self.rays = RayScene(mesh.vertices, mesh.faces, threads=threads)
        t0 = time.perf_counter()
        self.corner_normals = shading_normals(mesh.vertices, mesh.faces, mesh.normals, crease_angle)
        self.normals_seconds = time.perf_counter() - t0
        self.normals_source = "file" if mesh.normals is not None else f"computed (crease angle {crease_angle:g} deg)"
        self._welded = None

    @property
    def welded(self) -> tuple[np.ndarray, np.ndarray]:
        """``(faces (F, 3) int64 welded vertex indices, unit face normals
        (F, 3) float64)``: what the outline's depth test compares."""
        if self._welded is None:
            from toonbake.geometry import face_normals, weld

            unique, index = weld(self.mesh.vertices)
            faces = index[self.mesh.faces]
            fn = face_normals(unique, faces)
            self._welded = (faces, fn / np.maximum(np.linalg.norm(fn, axis=1, keepdims=True), 1e-300))
        return self._welded

    def trace(self, camera, *, samples: int = 1) -> Surface:
        """The nearest hit of every pixel sample of ``camera`` (:func:`trace`)."""
        return trace(self, camera, samples=samples)

    def points(self, surface: Surface) -> np.ndarray:
        """(H, W, K, 3) float64 hit points (zero on a miss)."""
        return surface.interpolate(self.mesh.corners)

    def normals(self, surface: Surface) -> tuple[np.ndarray, np.ndarray]:
        """The mesh's normals interpolated at the hits, averaged over each
        pixel's samples: ``(normals (H, W, 3) float32 unit, zero where
        nothing was hit; coverage (H, W) float32)``."""
        n = surface.interpolate(self.corner_normals)
        n /= np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-30)
        return unit(n.sum(axis=2)), surface.coverage

    def uvs(self, surface: Surface) -> np.ndarray:
        """(H, W, K, 2) float64 texture coordinates at the hits."""
        if self.mesh.uvs is None:
            raise MeshError(
                "the mesh has no texture coordinates (vt): render the low mesh the bake wrote (NAME.low.obj)"
            )
        return surface.interpolate(self.mesh.uvs[self.mesh.faces])


def unit(n: np.ndarray) -> np.ndarray:
    """``n`` (..., 3) normalised along its last axis, zero where it is
    zero: float32 (a render's normal images)."""
    length = np.linalg.norm(n, axis=-1, keepdims=True)
    return np.divide(n, length, out=np.zeros_like(n), where=length > 0).astype(np.float32)


def _scene_and_mesh(scene_or_mesh):
    """(RayScene, mesh or None) of what :func:`trace` was given."""
    from toonbake.rays import RayScene

    if isinstance(scene_or_mesh, MeshScene):
        return scene_or_mesh.rays, scene_or_mesh.mesh
    if isinstance(scene_or_mesh, RayScene):
        return scene_or_mesh, None
    return RayScene(scene_or_mesh.vertices, scene_or_mesh.faces), scene_or_mesh


def trace_blocks(scene_or_mesh, camera, *, samples: int = 1):
    """:func:`trace` block by block: yields ``(r0, r1, surface)``, the
    :class:`Surface` of image rows ``r0:r1`` (``t`` float64), at most
    :data:`BLOCK_RAYS` rays (but one row) each, top to bottom. For renders
    that reduce each block at once (a billboard keeps no hit buffers)."""
    from toonbake.raster import sample_offsets

    if not isinstance(samples, (int, np.integer)) or samples < 1:
        raise OptionError("samples", f"must be 1 or more, not {samples}")
    rays, mesh = _scene_and_mesh(scene_or_mesh)
    offsets = sample_offsets(int(samples))  # (K, 2), x right, y down, in [0, 1)
    k = len(offsets)
    width, height = camera.width, camera.height
    columns = np.arange(width, dtype=np.float64)
    rows_per_block = max(1, BLOCK_RAYS // (width * k))
    for r0 in range(0, height, rows_per_block):
        r1 = min(height, r0 + rows_per_block)
        xy = np.empty((r1 - r0, width, k, 2))
        xy[..., 0] = columns[None, :, None] + offsets[None, None, :, 0]
        xy[..., 1] = np.arange(r0, r1, dtype=np.float64)[:, None, None] + offsets[None, None, :, 1]
        origins, directions, tfar = camera.rays(xy)
        hits = rays.intersect(origins, directions, tfar)
        shape = (r1 - r0, width, k)
        yield (
            r0,
            r1,
            Surface(
                hits.prim.reshape(shape), hits.u.reshape(shape), hits.v.reshape(shape), hits.t.reshape(shape), mesh=mesh
            ),
        )


def trace(scene_or_mesh, camera, *, samples: int = 1) -> Surface:
    """The nearest hit of every pixel sample of a camera.

    Parameters
    ----------
    scene_or_mesh : MeshScene, toonbake.rays.RayScene or Mesh
        What to trace; a Mesh is uploaded to Embree for this one call (build a
        :class:`MeshScene` to trace it from several cameras).
    camera : Camera or Cell
        Anything with ``width``, ``height`` and ``rays(xy)``.
    samples : int
        Rays per pixel, at :func:`toonbake.raster.sample_offsets`.

    Returns
    -------
    Surface
        ``(height, width, samples)`` triangle, barycentrics and depth
        (float32) of every sample's nearest hit; ``prim`` -1 on a miss.

    Examples
    --------
    A unit sphere seen orthographically: the centre ray hits the front of
    the sphere, one radius nearer than the centre.

    >>> from toonbake.procedural import icosphere
    >>> ball = icosphere(4)
    >>> camera = make_camera("front", bounding_sphere(ball.vertices), width=5, height=5)
    >>> surface = trace(ball, camera)
    >>> surface.prim.shape, bool(surface.hit[2, 2, 0]), bool(surface.hit[0, 0, 0])
    ((5, 5, 1), True, False)
    >>> round(float(surface.depth[2, 2, 0]), 2)  # 2 r in front of the centre, less the radius
    1.0
    >>> np.round(surface.points()[2, 2, 0], 2) + 0.0
    array([0., 0., 1.])
    """
    width, height = camera.width, camera.height
    prim = t = u = v = None
    mesh = None
    for r0, r1, block in trace_blocks(scene_or_mesh, camera, samples=samples):
        if prim is None:
            shape = (height, width, block.samples)
            prim = np.empty(shape, np.int64)
            u, v, t = (np.empty(shape, np.float32) for _ in range(3))
            mesh = block.mesh
        prim[r0:r1], u[r0:r1], v[r0:r1], t[r0:r1] = block.prim, block.u, block.v, block.t
    return Surface(prim, u, v, t, mesh=mesh)
