"""Procedural meshes: analytic test surfaces and the project's sample assets.

Everything here is deterministic (fixed formulas or a seeded generator given
explicitly), so generated files are byte-identical between runs.
"""

from __future__ import annotations

import numpy as np

from toonbake.meshio import Mesh


def grid_faces(nx: int, ny: int) -> np.ndarray:
    """(2 nx ny, 3) faces of an (ny+1) x (nx+1) vertex grid, row-major, each
    cell split along its (i, j)-(i+1, j+1) diagonal, counter-clockwise seen
    from +z when rows go up in y."""
    i, j = np.meshgrid(np.arange(nx), np.arange(ny))
    a = (j * (nx + 1) + i).ravel()
    b, c, d = a + 1, a + nx + 2, a + nx + 1
    return np.concatenate([np.stack([a, b, c], 1), np.stack([a, c, d], 1)]).astype(np.int64)


def heightfield(height, gradient, cells: int, *, extent: float = 1.0) -> Mesh:
    """A relief z = height(x, y) over [0, extent]^2 on a ``cells`` x ``cells``
    grid, with the analytic normals normalize(-dh/dx, -dh/dy, 1) stored at
    its vertices and UVs u = x / extent, v = y / extent.

    ``height(x, y)`` and ``gradient(x, y) -> (dh/dx, dh/dy)`` take arrays.
    """
    g = np.linspace(0.0, extent, cells + 1)
    x, y = np.meshgrid(g, g)
    x, y = x.ravel(), y.ravel()
    z = np.asarray(height(x, y), dtype=np.float64)
    hx, hy = gradient(x, y)
    n = np.stack([-np.asarray(hx, float), -np.asarray(hy, float), np.ones_like(z)], axis=1)
    n /= np.linalg.norm(n, axis=1)[:, None]
    return Mesh(
        vertices=np.stack([x, y, z], axis=1),
        faces=grid_faces(cells, cells),
        normals=n,
        uvs=np.stack([x / extent, y / extent], axis=1),
    )


def quad(extent: float = 1.0, z: float = 0.0) -> Mesh:
    """Two triangles covering [0, extent]^2 at height z, UVs = (x, y) / extent, normal +z."""
    v = np.array([[0, 0, z], [extent, 0, z], [extent, extent, z], [0, extent, z]], dtype=np.float64)
    return Mesh(
        vertices=v,
        faces=np.array([[0, 1, 2], [0, 2, 3]], dtype=np.int64),
        normals=np.tile([0.0, 0.0, 1.0], (4, 1)),
        uvs=v[:, :2] / extent,
    )


def icosphere(subdivisions: int, radius: float = 1.0) -> Mesh:
    """A unit icosphere with exact radial normals (no UVs)."""
    phi = (1 + 5**0.5) / 2
    v = np.array(
        [
            [-1, phi, 0],
            [1, phi, 0],
            [-1, -phi, 0],
            [1, -phi, 0],
            [0, -1, phi],
            [0, 1, phi],
            [0, -1, -phi],
            [0, 1, -phi],
            [phi, 0, -1],
            [phi, 0, 1],
            [-phi, 0, -1],
            [-phi, 0, 1],
        ],
        dtype=np.float64,
    )
    f = np.array(
        [
            [0, 11, 5],
            [0, 5, 1],
            [0, 1, 7],
            [0, 7, 10],
            [0, 10, 11],
            [1, 5, 9],
            [5, 11, 4],
            [11, 10, 2],
            [10, 7, 6],
            [7, 1, 8],
            [3, 9, 4],
            [3, 4, 2],
            [3, 2, 6],
            [3, 6, 8],
            [3, 8, 9],
            [4, 9, 5],
            [2, 4, 11],
            [6, 2, 10],
            [8, 6, 7],
            [9, 8, 1],
        ],
        dtype=np.int64,
    )
    v /= np.linalg.norm(v, axis=1)[:, None]
    for _ in range(subdivisions):
        edges = np.sort(np.concatenate([f[:, [0, 1]], f[:, [1, 2]], f[:, [2, 0]]]), axis=1)
        unique, inverse = np.unique(edges, axis=0, return_inverse=True)
        mid = v[unique].mean(axis=1)
        mid /= np.linalg.norm(mid, axis=1)[:, None]
        m = inverse.reshape(3, -1).T + len(v)  # midpoints of edges 01, 12, 20
        v = np.concatenate([v, mid])
        a, b, c = f[:, 0], f[:, 1], f[:, 2]
        f = np.concatenate(
            [
                np.stack([a, m[:, 0], m[:, 2]], 1),
                np.stack([b, m[:, 1], m[:, 0]], 1),
                np.stack([c, m[:, 2], m[:, 1]], 1),
                m,
            ]
        )
    return Mesh(vertices=v * radius, faces=f, normals=v.copy())


def relief_box(cells: int = 48, *, bumps: int = 3, amplitude: float = 0.03) -> Mesh:
    """A closed cube [-1, 1]^3 with sharp edges and a relief on its faces:
    each face a ``cells`` x ``cells`` grid pushed out along its normal by
    ``amplitude sin(pi bumps s) sin(pi bumps t)`` (s, t in [0, 1] across the
    face), zero on the cube's edges, so they stay straight and sharp.
    Adjacent faces' edge vertices coincide exactly (one welded surface).
    No normals: they are computed, sharp across the 90-degree edges."""
    g = np.linspace(-1.0, 1.0, cells + 1)
    a, b = np.meshgrid(g, g)
    a, b = a.ravel(), b.ravel()
    h = amplitude * np.sin(np.pi * bumps * (a + 1) / 2) * np.sin(np.pi * bumps * (b + 1) / 2)
    f = grid_faces(cells, cells)
    vertices, faces = [], []
    for axis in range(3):
        for sign in (1.0, -1.0):
            p = np.empty((len(a), 3))
            u, w = (axis + 1) % 3, (axis + 2) % 3
            p[:, axis] = sign * (1.0 + h)
            p[:, u], p[:, w] = a, b
            # The grid winds counter-clockwise about +axis (u x w = axis): flip for -axis.
            faces.append((f if sign > 0 else f[:, ::-1]) + sum(len(v) for v in vertices))
            vertices.append(p)
    return Mesh(vertices=np.concatenate(vertices), faces=np.concatenate(faces))


def _smoothstep(e0, e1, x):
    t = np.clip((x - e0) / (e1 - e0), 0.0, 1.0)
    return t * t * (3 - 2 * t)


def brick_height(
    x, y, *, rows: int = 8, bricks: int = 4, mortar: float = 0.012, bevel: float = 0.02, depth: float = 0.03
):
    """Height of a carved brick wall over the unit square: bricks of
    1/bricks x 1/rows in a running bond, mortar grooves ``depth`` deep with
    bevelled edges, and a faint deterministic chisel texture on each brick."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    bh, bw = 1.0 / rows, 1.0 / bricks
    row = np.floor(y / bh)
    xs = x + 0.5 * bw * (row % 2)
    col = np.floor(xs / bw)
    dx = np.minimum(xs - col * bw, (col + 1) * bw - xs)
    dy = np.minimum(y - row * bh, (row + 1) * bh - y)
    d = np.minimum(dx, dy)  # distance to the nearest mortar line
    face = _smoothstep(mortar, mortar + bevel, d)
    seed = np.sin(row * 12.9898 + col * 78.233) * 43758.5453
    phase = seed - np.floor(seed)
    chisel = 0.002 * np.sin(2 * np.pi * (9 * x + 5 * y + phase)) * np.sin(2 * np.pi * (7 * y - 3 * x + 2 * phase))
    tilt = 0.004 * (phase - 0.5) * (x - (col * bw - 0.5 * bw * (row % 2)) - 0.5 * bw) / bw
    return depth * face + face * (chisel + tilt)


def brick_wall(cells: int = 512) -> Mesh:
    """The paper's canonical bump-mapped surface: a carved brick relief on
    the unit square (z up), ``2 cells^2`` faces, UVs = (x, y). Normals are
    left to the baker (computed from the faces)."""
    g = np.linspace(0.0, 1.0, cells + 1)
    x, y = np.meshgrid(g, g)
    x, y = x.ravel(), y.ravel()
    return Mesh(
        vertices=np.stack([x, y, brick_height(x, y)], axis=1),
        faces=grid_faces(cells, cells),
        uvs=np.stack([x, y], axis=1),
    )


def cube_sphere(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Unit directions and faces of a sphere made of the six n x n gridded
    faces of a cube (12 n^2 triangles), seams welded."""
    g = np.linspace(-1.0, 1.0, n + 1)
    a, b = np.meshgrid(g, g)
    a, b = a.ravel(), b.ravel()
    one = np.ones_like(a)
    sides = [(one, a, b), (-one, b, a), (a, one, b), (b, -one, a), (a, b, one), (b, a, -one)]
    pts = np.concatenate([np.stack(s, axis=1) for s in sides])
    faces = np.concatenate([grid_faces(n, n) + k * (n + 1) ** 2 for k in range(6)])
    # Mirror-image sides are wound the other way: make every face point out.
    c = pts[faces]
    flip = np.einsum("ij,ij->i", np.cross(c[:, 1] - c[:, 0], c[:, 2] - c[:, 0]), c.mean(axis=1)) < 0
    faces[flip] = faces[flip][:, ::-1]
    key = np.round(pts, 12)
    unique, inverse = np.unique(key, axis=0, return_inverse=True)
    dirs = unique / np.linalg.norm(unique, axis=1)[:, None]
    return dirs, inverse.reshape(-1)[faces]


def noisy_rock(n: int = 204, *, seed: int = 7) -> Mesh:
    """A lumpy rock: a cube sphere (12 n^2 faces; n=204 gives ~500k) displaced
    by a sum of random-phase spherical waves from a seeded generator."""
    dirs, faces = cube_sphere(n)
    rng = np.random.default_rng(seed)
    r = np.ones(len(dirs))
    for octave in range(6):
        freq = 2.0 * 2**octave
        amp = 0.12 / 1.8**octave
        for _ in range(4):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            r += amp * np.sin(freq * (dirs @ axis) + rng.uniform(0, 2 * np.pi)) / 4
    r *= 1.0 - 0.25 * np.clip(dirs[:, 1], 0, None) ** 3  # a flatter top
    return Mesh(vertices=dirs * r[:, None] * [1.0, 0.7, 0.85], faces=faces)


def holed_plate(
    holes: int = 3, *, side: int = 64, rings: int = 24, layers: int = 12, radius: float = 0.5, thickness: float = 0.4
) -> Mesh:
    """A mechanical part: a flat bar of ``holes`` square tiles, each pierced
    by a round through-hole (genus = holes), all edges sharp 90-degree
    creases. Tile i spans x in [2i-1, 2i+1], y in [-1, 1]; z in
    [-thickness/2, thickness/2]. Each tile face is ``4 side`` points around by
    ``rings`` rings (circle to square); walls have ``layers`` rows. Closed and
    watertight (positions welded)."""
    k = np.arange(side) / side
    one = np.ones(side)
    # The square's boundary, counter-clockwise from (1, -1); sides sampled
    # alike so neighbouring tiles share their points exactly.
    square = np.concatenate(
        [
            np.stack([one, -1 + 2 * k], 1),
            np.stack([1 - 2 * k, one], 1),
            np.stack([-one, 1 - 2 * k], 1),
            np.stack([-1 + 2 * k, -one], 1),
        ]
    )
    n = len(square)
    circle = radius * square / np.linalg.norm(square, axis=1)[:, None]
    t = np.linspace(0.0, 1.0, rings + 1)
    ring = circle[None, :, :] * (1 - t)[:, None, None] + square[None, :, :] * t[:, None, None]  # (R+1, n, 2)
    h = thickness / 2
    verts, faces = [], []

    def add(points3, tris):
        faces.append(tris + sum(len(v) for v in verts))
        verts.append(points3)

    def grid(rows, cols, closed):
        """Faces of a rows x cols vertex grid, wrapping around the columns if closed."""
        c1 = cols if closed else cols - 1
        r, c = np.meshgrid(np.arange(rows - 1), np.arange(c1), indexing="ij")
        a = r * cols + c
        b = r * cols + (c + 1) % cols
        return np.concatenate(
            [np.stack([a, b, b + cols], -1).reshape(-1, 3), np.stack([a, b + cols, a + cols], -1).reshape(-1, 3)]
        )

    face_tris = grid(rings + 1, n, True)
    wall_z = np.linspace(-h, h, layers + 1)
    for i in range(holes):
        xy = ring.reshape(-1, 2) + [2.0 * i, 0.0]
        for z in (h, -h):
            add(np.column_stack([xy, np.full(len(xy), z)]), face_tris)
        hole = circle + [2.0 * i, 0.0]
        add(np.concatenate([np.column_stack([hole, np.full(n, z)]) for z in wall_z]), grid(layers + 1, n, True))
    # The bar's outer boundary, counter-clockwise, through the tiles' own points.
    bottom = np.concatenate([square[3 * side : 4 * side] + [2.0 * i, 0] for i in range(holes)])
    right = square[0:side] + [2.0 * (holes - 1), 0]
    top = np.concatenate([square[side : 2 * side] + [2.0 * i, 0] for i in reversed(range(holes))])
    left = square[2 * side : 3 * side]
    outline = np.concatenate([bottom, right, top, left])
    m = len(outline)
    add(np.concatenate([np.column_stack([outline, np.full(m, z)]) for z in wall_z]), grid(layers + 1, m, True))

    from toonbake.geometry import face_normals, weld

    vertices = np.concatenate(verts)
    f = np.concatenate(faces)
    unique, index = weld(vertices)
    f = index[f]
    # Orient every face outwards: z faces by their side, walls away from the
    # hole's axis or out of the bar.
    fn = face_normals(unique, f)
    c = unique[f].mean(axis=1)
    expected = np.zeros_like(c)
    on_top = np.abs(np.abs(c[:, 2]) - h) < 1e-12
    expected[on_top, 2] = np.sign(c[on_top, 2])
    tile = np.clip(np.round(c[:, 0] / 2.0), 0, holes - 1)
    local = c[:, :2] - np.column_stack([2.0 * tile, np.zeros(len(c))])
    in_hole = ~on_top & (np.linalg.norm(local, axis=1) < radius + 1e-9)
    expected[in_hole, :2] = -local[in_hole]
    outer = ~on_top & ~in_hole
    expected[outer, :2] = np.where(np.abs(local[outer]) >= 1 - 1e-9, np.sign(local[outer]), 0.0)
    flip = np.einsum("ij,ij->i", fn, expected) < 0
    f[flip] = f[flip][:, ::-1]
    keep = np.linalg.norm(face_normals(unique, f), axis=1) > 0
    return Mesh(vertices=unique, faces=f[keep])


def ramp_images() -> dict:
    """The sample ramp images, as float RGB(A) arrays of display (sRGB) values:
    ``sunset`` n x 1 (a four-tone shade ramp) and ``packed`` n x 2 (the
    paper's packed form: row 0 a three-tone shade ramp, row 1 edge weights,
    0 where 1 - M < 62/64, i.e. outlines where M > 1/32)."""
    sunset = np.array([[0.20, 0.12, 0.32], [0.62, 0.24, 0.36], [0.95, 0.55, 0.30], [1.00, 0.90, 0.62]])
    sunset = np.repeat(sunset, 16, axis=0)[None, :, :]  # 1 x 64
    tones = np.array([[0.18, 0.26, 0.42], [0.45, 0.62, 0.74], [0.90, 0.95, 0.92]])
    shade_row = np.repeat(tones, [22, 21, 21], axis=0)
    edge_row = np.zeros((64, 3))
    edge_row[62:] = 1.0
    packed = np.stack([shade_row, edge_row])  # 2 x 64
    return {"sunset": sunset.astype(np.float32), "packed": packed.astype(np.float32)}


def objects(parts: dict) -> Mesh:
    """One mesh of several named objects (``{name: Mesh}``, in order): the
    faces of each after the last, ``groups`` and ``face_group`` set."""
    meshes = list(parts.values())
    base = np.cumsum([0] + [len(m.vertices) for m in meshes[:-1]])
    return Mesh(
        vertices=np.concatenate([m.vertices for m in meshes]),
        faces=np.concatenate([m.faces + b for m, b in zip(meshes, base)]),
        groups=tuple(parts),
        face_group=np.repeat(np.arange(len(meshes), dtype=np.int32), [len(m.faces) for m in meshes]),
    )


def _waves(dirs: np.ndarray, rng, octaves, amplitude: float) -> np.ndarray:
    """(V,) a sum of random-phase spherical waves over unit ``dirs``, octave
    k of frequency 2^(k+1) and amplitude ``amplitude`` / 1.8^k."""
    out = np.zeros(len(dirs))
    for octave in octaves:
        for _ in range(4):
            axis = rng.normal(size=3)
            axis /= np.linalg.norm(axis)
            out += amplitude / 1.8**octave * np.sin(2.0 * 2**octave * (dirs @ axis) + rng.uniform(0, 2 * np.pi)) / 4
    return out


def _turn_z(points: np.ndarray, degrees: float) -> np.ndarray:
    c, s = np.cos(np.radians(degrees)), np.sin(np.radians(degrees))
    return points @ np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]).T


def prop(n: int = 40, *, low_n: int = 6) -> tuple[Mesh, Mesh]:
    """A small prop of three objects close together, y up: a stone slab, a
    lumpy stone lying on it and a hexagonal crystal leaning beside the
    stone. Returns ``(high, low)``: the high objects ``Slab_high``,
    ``Stone_high``, ``Crystal_high`` are cube spheres of 12 n^2 faces with
    their detail (tile grooves, lumps, the crystal's six facets); the low
    ones ``Slab_low``, ``Stone_low``, ``Crystal_low`` cube spheres of
    12 low_n^2 faces with the same overall forms and no detail, without UVs
    (``bake --match names`` unwraps them)."""

    def make(k: int, detail: bool) -> Mesh:
        dirs, faces = cube_sphere(k)
        rng = np.random.default_rng(11)
        # Slab: a rounded pillow, tiles grooved into its top.
        slab = dirs * [1.3, 0.16, 0.9]
        if detail:
            x, z = slab[:, 0], slab[:, 2]
            # Grooves a few grid cells wide (0.07 each side): narrower ones alias into zigzags.
            groove = np.maximum(
                _smoothstep(0.07, 0.0, np.abs(np.mod(x + 0.25, 0.5) - 0.25)),
                _smoothstep(0.07, 0.0, np.abs(np.mod(z + 0.25, 0.5) - 0.25)),
            )
            slab[:, 1] -= 0.03 * groove * _smoothstep(0.3, 0.8, dirs[:, 1])
        slab += [0.0, 0.16, 0.0]
        # Stone: lumps of low frequency (its form) and high (detail).
        r = 1.0 + _waves(dirs, rng, range(2), 0.12)
        lumps = _waves(dirs, rng, range(2, 6), 0.12)
        stone = dirs * (r + (lumps if detail else 0.0))[:, None] * [0.5, 0.38, 0.45] + [-0.4, 0.62, 0.05]
        # Crystal: a round spindle; its high version hexagonal in section.
        radius = 0.17 * (1.0 - 0.75 * np.clip(dirs[:, 1], 0.0, None) ** 2)
        if detail:
            angle = np.arctan2(dirs[:, 2], dirs[:, 0])
            radius = radius * np.cos(np.pi / 6) / np.cos(np.mod(angle, np.pi / 3) - np.pi / 6)
        ring = np.hypot(dirs[:, 0], dirs[:, 2])
        scale = np.where(ring > 0, radius / np.maximum(ring, 1e-12), 0.0)
        crystal = np.stack([dirs[:, 0] * scale, 0.62 * dirs[:, 1], dirs[:, 2] * scale], axis=1)
        crystal = _turn_z(crystal, -22.0) + [0.42, 0.86, -0.05]
        suffix = "_high" if detail else "_low"
        return objects(
            {
                f"{name}{suffix}": Mesh(vertices=v, faces=faces)
                for name, v in (("Slab", slab), ("Stone", stone), ("Crystal", crystal))
            }
        )

    return make(n, True), make(low_n, False)


def mossy_rock(n: int = 48, *, seed: int = 3) -> Mesh:
    """A vertex-coloured rock (12 n^2 faces; the albedo sample): the lumpy
    rock of :func:`noisy_rock`, painted grey-brown stone with darker strata
    and moss on the faces that look up (y), mottled. Colours (``colour``)
    are 8-bit sRGB values, as a PLY or OBJ file holds them."""
    from toonbake.albedo import vertex_colour

    rock = noisy_rock(n, seed=seed)
    dirs = rock.vertices / np.linalg.norm(rock.vertices, axis=1)[:, None]
    rng = np.random.default_rng(seed + 1)
    mottle = 0.5 + _waves(dirs, rng, range(2, 5), 1.2)
    stone = np.array([0.46, 0.42, 0.38]) + np.clip(mottle, 0.0, 1.0)[:, None] * [0.2, 0.18, 0.15]
    stone *= (0.88 + 0.12 * np.sin(26.0 * rock.vertices[:, 1] + 3.0 * mottle))[:, None]  # strata
    moss = _smoothstep(0.35, 0.6, dirs[:, 1] + 0.25 * (mottle - 0.5))[:, None]
    srgb = stone * (1 - moss) + np.array([0.36, 0.5, 0.17]) * (0.85 + 0.3 * mottle[:, None]) * moss
    srgb = np.round(np.clip(srgb, 0.0, 1.0) * 255) / 255
    return rock.replace(colour=vertex_colour(srgb, linear=False))
