"""Bake groups: the objects of the low mesh paired with the high mesh's by
name (``bake --match names``), so that a low object's rays hit only its
own high objects (a sphere inside a shell does not bake the shell).

Names are the files' objects (:attr:`toonbake.meshio.Mesh.groups`: OBJ
``o`` names, else ``g``; glTF node names). Two names pair when they are
equal once a suffix ``_low``, ``_lo``, ``_high`` or ``_hi`` is taken off
and case is ignored: ``Rock_LOW`` pairs with ``rock_high`` and ``rock``. A
mesh of one object is one object named ""; it pairs only with another
mesh of one object. Several high objects may share a low object's name
(all are its); an object of either mesh that pairs with nothing is an
error listing them all.

The rays: one Embree scene per low object, of its high objects' faces
(:class:`toonbake.rays.RayScene`), the hits' triangles mapped back to
the whole high mesh's, so that everything after the casting (normals,
maps) is the ungrouped bake's.
"""

from __future__ import annotations

import re
import time

import numpy as np

from toonbake.errors import MeshError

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
    ``face_group``). MeshError when the names do not pair."""

    def __init__(self, high, low, *, threads=None):
        t0 = time.perf_counter()
        self.low_names, self.low_group = _objects(low)
        self.high_names, high_group = _objects(high)
        self.pairs = match_names(self.low_names, self.high_names)
        self.scenes = []
        self.high_faces = []
        for p in self.pairs:
            subset = np.flatnonzero(np.isin(high_group, p)).astype(np.int64)
            self.scenes.append(_Subset(high.vertices, high.faces, subset, threads=threads))
            self.high_faces.append(len(subset))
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
                rays.origins[r], rays.directions[r], rays.tfar[r], rays.two_sided, rays.offset, rays.normal[sel], None if rays.reach is None else rays.reach[sel]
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
        return SampleHits(prim, u, v, dist, normals[hit], cast=cast, rejected=rejected, wrong_side=wrong_side, seconds=seconds)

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
