"""UDIM tiles: a low mesh whose UVs span several unit squares.

Tile number ``1001 + floor(u) + 10 floor(v)`` for u in [0, 10), v >= 0, as
Mari, Substance Painter and Blender number them. Each face lies in one
tile (corners within :data:`TOLERANCE` of its closed square); each used
tile is baked as a map of its own, its UVs shifted into [0, 1), the other
tiles' faces left out of its raster, the high mesh's ray scene built once
(:func:`bake_tiles`).
"""

from __future__ import annotations

import numpy as np

from toonbake.errors import MeshError

#: UVs this close (in UV units) outside a tile's square still belong to it:
#: a face ending at u = 1 exactly, or written with rounding, is not a straddler.
TOLERANCE = 1e-6
#: UDIM tiles are 10 wide.
TILES_ACROSS = 10


def tile_offset(tile: int) -> np.ndarray:
    """(2,) float64 the (u, v) of tile number ``tile``'s lower-left corner."""
    t = int(tile) - 1001
    return np.array([t % TILES_ACROSS, t // TILES_ACROSS], dtype=np.float64)


def face_tiles(uvs: np.ndarray, faces: np.ndarray, *, what: str = "--low") -> np.ndarray:
    """(F,) int64 UDIM tile number of each face of UVs ``uvs`` (V, 2) and
    ``faces`` (F, 3): the tile its UV centroid lies in (one just below 0
    counts as in tile 0).

    MeshError (one line, naming ``what`` and a face) for a face wholly
    below u = 0 or v = 0 (wrapped UVs), one centred at u >= 10 (tiling
    beyond the ten tiles across), and, when faces use tiles other than
    1001, a face straddling tiles. A layout within tile 1001 may overhang
    its square a little (scanned meshes such as spot do): the overhang is
    cropped, as it always was."""
    corners = np.asarray(uvs, dtype=np.float64)[np.asarray(faces, dtype=np.int64)]  # (F, 3, 2)
    below = (corners.max(axis=1) < -TOLERANCE).any(axis=1)
    if below.any():
        f = int(np.flatnonzero(below)[0])
        u, v = corners[f].max(axis=0)
        raise MeshError(
            f"{what}: UVs below 0 (face {f} lies wholly at u <= {u:.6g} or v <= {v:.6g}; {int(below.sum())} of {len(below)} faces do; "
            f"min u={corners[..., 0].min():.6g}, v={corners[..., 1].min():.6g}): UDIM tiles start at (0, 0); wrapped UVs cannot be baked"
        )
    centre = corners.mean(axis=1)
    cell = np.floor(np.maximum(centre, 0.0)).astype(np.int64)  # (F, 2)
    wide = cell[:, 0] >= TILES_ACROSS
    if wide.any():
        f = int(np.flatnonzero(wide)[0])
        raise MeshError(
            f"{what}: UVs at u >= {TILES_ACROSS} (face {f} at u={centre[f, 0]:.6g}; max u {corners[..., 0].max():.6g}): "
            f"UDIM tiles are {TILES_ACROSS} wide; tiling UVs beyond that cannot be baked"
        )
    tiles = 1001 + cell[:, 0] + TILES_ACROSS * cell[:, 1]
    if not is_tiled(tiles):
        return tiles
    out = (corners < cell[:, None, :] - TOLERANCE) | (corners > cell[:, None, :] + 1 + TOLERANCE)
    bad = out.any(axis=(1, 2))
    if bad.any():
        f = int(np.flatnonzero(bad)[0])
        c = corners[f]
        raise MeshError(
            f"{what}: face {f} straddles UDIM tiles (corners at u,v = "
            + "; ".join(f"{a:.6g},{b:.6g}" for a, b in c)
            + f"; {int(bad.sum())} of {len(bad)} faces straddle): each face must lie in one unit square of UV space"
        )
    return tiles


def is_tiled(tiles: np.ndarray) -> bool:
    """Whether faces lie outside tile 1001: the bake then writes one map per tile."""
    return bool(len(tiles)) and bool((np.asarray(tiles) != 1001).any())


def tile_uvs(uvs: np.ndarray, faces: np.ndarray, tile: int) -> np.ndarray:
    """(V, 2) float64 ``uvs`` shifted so tile ``tile`` is [0, 1]^2, NaN at the
    vertices no face of the tile uses: the rasteriser skips faces with
    non-finite UVs, so only the tile's faces are baked into its map."""
    uvs = np.asarray(uvs, dtype=np.float64)
    faces = np.asarray(faces, dtype=np.int64)
    mine = face_tiles(uvs, faces) == tile
    used = np.zeros(len(uvs), dtype=bool)
    used[faces[mine].reshape(-1)] = True
    out = np.full(uvs.shape, np.nan)
    out[used] = uvs[used] - tile_offset(tile)
    return out


def bake_tiles(high, *, low, cage=None, settings, progress=None) -> dict:
    """``{tile: BakeResult}``, one bake per UDIM tile that ``low``'s faces
    use (ascending), each with that tile's faces only
    (:func:`toonbake.bake.bake` with ``tile``), all on one ray scene of
    ``high``. ``low`` must have UVs (given, not unwrapped). Each result's
    ``low`` is the whole low mesh with its own UVs."""
    from toonbake.bake import bake, check_budget, check_settings
    from toonbake.rays import RayScene

    if low is None or low.uvs is None:
        raise MeshError("--low: UDIM tiles need a low mesh with UVs")
    tiles = np.unique(face_tiles(low.uvs, low.faces))
    check_budget(settings.size, settings.samples, high, settings.max_memory, check_settings(settings))
    say = progress or (lambda stage: None)
    say("uploading the high mesh to Embree")
    scene = RayScene(high.vertices, high.faces, threads=settings.threads)
    results = {}
    for t in tiles:
        say(f"baking UDIM tile {int(t)}")
        result = bake(high, low=low, cage=cage, settings=settings, progress=progress, tile=int(t), scene=scene)
        result.seconds["scene"] = scene.upload_seconds + scene.commit_seconds if not results else 0.0
        results[int(t)] = result
    return results


_PER_TILE = ("texels", "samples", "rays")
_SAME = ("per_texel", "per_sample")  # settings, not counts: equal in every tile


def combined_stats(results: dict) -> dict:
    """The report's statistics of a tiled bake, from ``{tile: BakeResult}``:
    counts (``texels``, ``samples``, ``rays``) summed over the tiles, the
    rest as the first tile's (bake ``groups`` with their counts summed),
    and ``tiles``: per tile, its own counts,
    coverage and map info (each tile's PNG is scaled by its own)."""
    import copy

    first = next(iter(results.values()))
    stats = copy.deepcopy(first.stats)
    for section in _PER_TILE:
        for key, value in stats[section].items():
            if key not in _SAME and isinstance(value, int):
                stats[section][key] = int(sum(r.stats[section][key] for r in results.values()))
    hit_max = [r.stats["distance"]["hit_max"] for r in results.values()]
    stats["distance"]["hit_max"] = float(max(hit_max))
    hits = [r.stats["samples"]["total"] - r.stats["samples"]["missed"] for r in results.values()]
    means = [r.stats["distance"]["hit_mean"] for r in results.values()]
    stats["distance"]["hit_mean"] = float(np.dot(hits, means) / max(sum(hits), 1))
    stats["atlas"]["coverage"] = float(np.mean([r.stats["atlas"]["coverage"] for r in results.values()]))
    stats.pop("map_info", None)
    if "groups" in stats:  # bake groups: each object's counts over the tiles it lies in
        for g, group in enumerate(stats["groups"]):
            for key in ("texels", "samples", "missed"):
                group[key] = int(sum(r.stats["groups"][g][key] for r in results.values()))
    stats["tiles"] = [
        {
            "tile": int(t),
            **{k: r.stats[k] for k in _PER_TILE},
            "coverage": r.stats["atlas"]["coverage"],
            "map_info": r.map_info,
        }
        for t, r in results.items()
    ]
    return stats


def combined_seconds(results: dict) -> dict:
    """Each stage's seconds summed over the tiles."""
    out: dict[str, float] = {}
    for r in results.values():
        for k, v in r.seconds.items():
            out[k] = out.get(k, 0.0) + v
    return out
