"""Bake groups: the objects of the low mesh paired with the high mesh's by
name (``bake --match names``), so that a low object's rays hit only its
own high objects (a sphere inside a shell does not bake the shell).

Names are the files' objects (:attr:`toonbake.meshio.Mesh.groups`: OBJ
``o`` names, else ``g``; glTF, FBX, COLLADA and 3DS node names). Two names pair when they are
equal once a suffix ``_low``, ``_lo``, ``_high`` or ``_hi`` is taken off
and case is ignored: ``Rock_LOW`` pairs with ``rock_high`` and ``rock``. A
mesh of one object is one object named ""; it pairs only with another
mesh of one object. Several high objects may share a low object's name
(all are its); an object of either mesh that pairs with nothing is an
error listing them all.

The rays: one Embree scene per low object, of its high objects' faces
(:class:`toonbake.rays.RayScene`), the hits' triangles mapped back to
the whole high mesh's, so that everything after the casting (normals,
maps) is the ungrouped bake's. Ambient occlusion (``--maps ao``) is cast
in the same scenes: only the group's own high objects occlude it, as in
Marmoset's and Substance's bake groups (an object's neighbour does not
darken it; baked together, without groups, it does).

``bake --split objects`` (no low mesh) makes the low mesh object by object
(:func:`split_low`): each object of the high mesh is decimated on its own,
all are unwrapped into one atlas (:func:`toonbake.unwrap.unwrap_objects`:
no chart spans two objects), and each low object is baked against its own
high object only (paired by index, not by name). The face budget
(``--faces``, ``--ratio`` or the default) is shared in proportion to the
objects' face counts, each object getting at least
:data:`SPLIT_MIN_FACES` (or all its faces, if it has fewer), so a small
object is not decimated away; the total may then exceed the budget by
that minimum per object.
"""

from __future__ import annotations

import re
import time

import numpy as np

from toonbake.errors import MeshError

#: Fewest faces an object of ``--split objects`` is decimated to.
SPLIT_MIN_FACES = 24
#: Suffixes taken off a name before pairing (case-insensitive).
SUFFIXES = ("_low", "_lo", "_high", "_hi")
_SUFFIX = re.compile(r"(?:" + "|".join(SUFFIXES) + r")$", re.IGNORECASE)


def base_name(name: str) -> str:
    """The name two paired objects share: without the suffix, lower case."""
    return _SUFFIX.sub("", name).lower()


def _objects(mesh) -> tuple[tuple[str, ...], np.ndarray]:
    if mesh.groups is None:
        return ("",), np.zeros(len(mesh.faces), np.int32)
    return tuple(mesh.groups), np.asarray(mesh.face_group, np.int32)


def match_names(low_names, high_names) -> list[np.ndarray]:
    """For each low object, the (K,) int64 indices of the high objects it
    pairs with (see the module notes). MeshError listing every object of
    either side that pairs with nothing."""
    high_base = [base_name(n) for n in high_names]
    pairs = [np.array([j for j, b in enumerate(high_base) if b == base_name(n)], np.int64) for n in low_names]
    used = set(int(j) for p in pairs for j in p)
    lonely_low = [n for n, p in zip(low_names, pairs) if len(p) == 0]
    lonely_high = [n for j, n in enumerate(high_names) if j not in used]
    if lonely_low or lonely_high:

        def show(names):
            return ", ".join(repr(n) if n else "(one unnamed object)" for n in names) or "none"

        raise MeshError(
            f"--match names: objects without a partner: low {show(lonely_low)}; high {show(lonely_high)} "
            f"(names pair without a {'/'.join(SUFFIXES)} suffix, ignoring case)"
        )
    return pairs


def check_names(low, high) -> list[np.ndarray]:
    """:func:`match_names` of two meshes' objects."""
    return match_names(_objects(low)[0], _objects(high)[0])


class _Subset:
    """A ray scene of some of a mesh's faces (``faces`` (K,) int64 indices)
    whose hits name the whole mesh's triangles."""

    def __init__(self, vertices, faces, subset, *, threads):
        from toonbake.rays import RayScene

        self.scene = RayScene(vertices, faces[subset], threads=threads)
        self.subset = subset

    def intersect(self, origins, directions, tfar):
        from toonbake.rays import Hits

        h = self.scene.intersect(origins, directions, tfar)
        prim = np.where(h.prim >= 0, self.subset[np.maximum(h.prim, 0)], -1)
        return Hits(prim=prim, u=h.u, v=h.v, t=h.t)


class GroupScenes:
    """The low objects' ray scenes and their counts for the report.

    high, low : :class:`toonbake.meshio.Mesh` (``low`` as baked, with its
    ``face_group``). MeshError when the names do not pair. ``by_index``:
    low object k is high object k's (``--split objects``), whatever the
    names."""

    def __init__(self, high, low, *, threads=None, by_index=False):
        t0 = time.perf_counter()
        self.low_names, self.low_group = _objects(low)
        self.high_names, high_group = _objects(high)
        if by_index:
            if len(self.low_names) != len(self.high_names):
                raise MeshError(
                    f"--split objects: {len(self.low_names)} low objects for {len(self.high_names)} high ones"
                )
            self.pairs = [np.array([k], np.int64) for k in range(len(self.low_names))]
        else:
            self.pairs = match_names(self.low_names, self.high_names)
        self.scenes = []
        self.high_faces = []
        # Each high face's scene (its first group's): the AO of a hit is cast
        # in it. A high object in two groups (two low objects of one name)
        # is the same faces in both scenes, so the choice changes nothing.
        self.face_scene = np.full(len(high.faces), -1, np.int64)
        for g, p in enumerate(self.pairs):
            subset = np.flatnonzero(np.isin(high_group, p)).astype(np.int64)
            self.scenes.append(_Subset(high.vertices, high.faces, subset, threads=threads))
            self.high_faces.append(len(subset))
            free = subset[self.face_scene[subset] < 0]
            self.face_scene[free] = g
        g = len(self.low_names)
        self.samples = np.zeros(g, np.int64)
        self.missed = np.zeros(g, np.int64)
        self.texel_group: dict[int, list] = {}  # object -> texels of its chart samples, per block
        self.seconds = time.perf_counter() - t0

    def nearest_hits(self, rays, tri, corner_normals, *, step, chart, texel):
        """:func:`toonbake.bake.nearest_hits` of a block of samples (their
        low triangles ``tri`` (N,), texels ``texel`` (N,); the first
        ``chart`` are chart samples), each against its low object's scene."""
        from toonbake.bake import SampleHits, SampleRays, nearest_hits

        group = self.low_group[tri]
        n = len(tri)
        chart = max(0, min(chart, n))
        prim = np.full(n, -1, np.int64)
        u = np.zeros(n, np.float32)
        v = np.zeros(n, np.float32)
        dist = np.full(n, np.inf)
        normals = np.zeros((n, 3), np.float32)
        wrong, cast, rejected, seconds = [], 0, 0, 0.0
        for g in np.unique(group):
            sel = np.flatnonzero(group == g)
            r = np.concatenate([sel, sel + n]) if rays.two_sided else sel
            sub = SampleRays(
                rays.origins[r],
                rays.directions[r],
                rays.tfar[r],
                rays.two_sided,
                rays.offset,
                rays.normal[sel],
                None if rays.reach is None else rays.reach[sel],
            )
            scene = self.scenes[g]
            t0 = time.perf_counter()
            hits = scene.intersect(sub.origins, sub.directions, sub.tfar)
            seconds += time.perf_counter() - t0
            c = nearest_hits(sub, hits, scene, corner_normals, step=step)
            prim[sel], u[sel], v[sel], dist[sel] = c.prim, c.u, c.v, c.distance
            normals[sel[c.prim >= 0]] = c.normals
            wrong.append(sel[c.wrong_side])
            cast += c.cast
            rejected += c.rejected
            seconds += c.seconds
            in_chart = sel < chart
            self.samples[g] += int(in_chart.sum())
            self.missed[g] += int((c.prim[in_chart] < 0).sum())
            self.texel_group.setdefault(int(g), []).append(np.unique(texel[sel[in_chart]]))
        hit = prim >= 0
        wrong_side = np.sort(np.concatenate(wrong)) if wrong else np.zeros(0, np.int64)
        return SampleHits(
            prim, u, v, dist, normals[hit], cast=cast, rejected=rejected, wrong_side=wrong_side, seconds=seconds
        )

    def occlusion(self, prim, points, normals, geometric, ids, **options):
        """:func:`toonbake.ao.occlusion` at hits on the high triangles
        ``prim`` (N,), each cast in its group's scene: other groups'
        objects do not occlude. ``options``: rays, distance, offset."""
        from toonbake.ao import occlusion

        ao = np.ones(len(prim), np.float32)
        scene = self.face_scene[prim]
        for g in np.unique(scene):
            sel = np.flatnonzero(scene == g)
            ao[sel] = occlusion(self.scenes[g].scene, points[sel], normals[sel], geometric[sel], ids[sel], **options)
        return ao

    def intersect(self, prim, origins, directions, tfar):
        """Rays of a map's own (``thickness``) from hits on the high
        triangles ``prim`` (N,), each cast in its group's scene, as
        :meth:`toonbake.rays.RayScene.intersect`: other groups' objects are
        not there to hit."""
        from toonbake.rays import Hits

        n = len(prim)
        out = Hits(
            prim=np.full(n, -1, np.int64),
            u=np.zeros(n, np.float32),
            v=np.zeros(n, np.float32),
            t=np.full(n, np.inf, np.float32),
        )
        scene = self.face_scene[prim]
        for g in np.unique(scene):
            sel = np.flatnonzero(scene == g)
            h = self.scenes[g].intersect(origins[sel], directions[sel], tfar)
            out.prim[sel], out.u[sel], out.v[sel], out.t[sel] = h.prim, h.u, h.v, h.t
        return out

    def report(self) -> list[dict]:
        """The report's ``groups``: per low object, its high objects, faces,
        covered texels, chart samples and the samples that missed."""
        out = []
        for g, name in enumerate(self.low_names):
            parts = self.texel_group.get(g, [])
            texels = len(np.unique(np.concatenate(parts))) if parts else 0
            out.append(
                {
                    "low": name,
                    "high": [self.high_names[j] for j in self.pairs[g]],
                    "faces": {"low": int((self.low_group == g).sum()), "high": int(self.high_faces[g])},
                    "texels": int(texels),
                    "samples": int(self.samples[g]),
                    "missed": int(self.missed[g]),
                }
            )
        return out


def split_budget(counts, total: int) -> np.ndarray:
    """(K,) int64 faces for objects of ``counts`` (K,) faces sharing a
    budget of ``total``: in proportion to their counts (largest remainders
    rounded up, ties to the first), then at least ``SPLIT_MIN_FACES`` (at
    most an object's own count)."""
    counts = np.asarray(counts, dtype=np.int64)
    exact = total * counts / max(int(counts.sum()), 1)
    share = np.floor(exact).astype(np.int64)
    rest = int(total - share.sum())
    if rest > 0:
        order = np.lexsort((np.arange(len(counts)), -(exact - share)))
        share[order[:rest]] += 1
    return np.minimum(np.maximum(share, SPLIT_MIN_FACES), counts)


def split_low(high, settings):
    """The low mesh of ``bake --split objects`` (see the module notes):
    :class:`toonbake.bake.LowMesh` whose objects are ``high``'s, in order,
    with its names and ``face_group``."""
    from toonbake import geometry
    from toonbake.bake import LowMesh, chart_gutter, target_faces
    from toonbake.meshio import Mesh
    from toonbake.simplify import decimate
    from toonbake.unwrap import unwrap_objects

    names, face_group = _objects(high)
    # Welded (files split vertices at seams; the surface is what counts),
    # without degenerate faces, each object's vertices its own.
    unique, index = geometry.weld(high.vertices)
    parts = []
    for k in range(len(names)):
        faces = index[high.faces[face_group == k]]
        faces = faces[(faces[:, 0] != faces[:, 1]) & (faces[:, 1] != faces[:, 2]) & (faces[:, 0] != faces[:, 2])]
        if len(faces) == 0:
            raise MeshError(f"--split objects: object {names[k]!r} has no faces with three distinct corners")
        used, faces = np.unique(faces, return_inverse=True)
        parts.append((unique[used], faces.reshape(-1, 3)))
    budget = split_budget([len(f) for _, f in parts], target_faces(len(high.faces), settings))
    objects = []
    for (vertices, faces), n in zip(parts, budget):
        objects.append(decimate(vertices, faces, int(n)) if n < len(faces) else (vertices, faces))
    unwrapped = unwrap_objects(
        objects,
        resolution=settings.size,
        padding=chart_gutter(settings),
        crease_angle=settings.crease_angle,
        charts=settings.charts,
    )
    vertices, faces, normals, uvs, base = [], [], [], [], 0
    for (v, f), uw in zip(objects, unwrapped):
        vertices.append(v[uw.source])
        normals.append(geometry.vertex_normals(v, f)[uw.source])
        uvs.append(uw.uvs)
        faces.append(uw.faces + base)
        base += len(uw.source)
    counts = [len(uw.faces) for uw in unwrapped]
    mesh = Mesh(
        vertices=np.concatenate(vertices),
        faces=np.concatenate(faces),
        normals=np.concatenate(normals),
        uvs=np.concatenate(uvs),
        groups=names if high.groups is not None else None,
        face_group=np.repeat(np.arange(len(names), dtype=np.int32), counts) if high.groups is not None else None,
    )
    first = unwrapped[0]
    return LowMesh(mesh=mesh, unwrapped=True, charts=first.charts, texels_per_unit=first.texels_per_unit)
