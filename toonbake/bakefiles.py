"""The files a bake writes: each map's EXR and PNG, the low mesh, its
tangents, and the JSON report (cli.md's ``toonbake bake`` outputs).

:func:`bake_paths` names them (the naming rule, in one place) and
:func:`write_bake` writes them, all or none (:class:`toonbake.outputs.OutputSet`),
so a Python caller of :func:`toonbake.bake.bake` gets the same files as the
command line. Kept apart from :mod:`toonbake.bake`, which computes the maps
and writes nothing.
"""

from __future__ import annotations

import os
import time
from concurrent.futures import ThreadPoolExecutor

from toonbake import maps as map_formats

#: The report's ``inputs`` keys, in the order they are recorded.
INPUT_NAMES = ("high", "low", "cage")


def bake_paths(out_dir: str | os.PathLike, name: str, maps=("normals",), tiles=None) -> dict[str, str]:
    """The files a bake writes, by suffix: each map's EXR and PNG, the low
    mesh (and its tangents, with the tangent map), the report. With UDIM
    ``tiles`` each map's files are per tile: ``NAME.1001.normals.exr``
    (suffix ``1001.normals.exr``).

    >>> bake_paths("out", "rock")["normals.png"] == os.path.join("out", "rock.normals.png")
    True
    >>> list(bake_paths("out", "rock", ("normals", "tangent")))  # doctest: +NORMALIZE_WHITESPACE
    ['normals.exr', 'normals.png', 'tangent.exr', 'tangent.png', 'low.obj', 'low.tangents.txt', 'bake.json']
    """
    out_dir = os.fspath(out_dir)
    suffixes = map_formats.file_suffixes(maps)
    map_files = suffixes if not tiles else [f"{t}.{s}" for t in tiles for s in suffixes]
    names = map_files + ["low.obj"] + (["low.tangents.txt"] if "tangent" in maps else []) + ["bake.json"]
    return {suffix: os.path.join(out_dir, f"{name}.{suffix}") for suffix in names}


def write_bake(
    result,
    out_dir: str | os.PathLike = ".",
    name: str = "bake",
    *,
    settings,
    inputs: dict | None = None,
    miss_mask: str | os.PathLike | None = None,
    depfile: str | os.PathLike | None = None,
    seconds: dict | None = None,
    started: float | None = None,
    exr_half: bool = False,
    progress=None,
) -> dict:
    """Write a bake's files into ``out_dir`` as ``NAME.*`` and return its report.

    Parameters
    ----------
    result : BakeResult or dict of int to BakeResult
        What :func:`toonbake.bake.bake` returned, or, for a UDIM bake,
        :func:`toonbake.udim.bake_tiles`'s ``{tile: BakeResult}`` (each map
        is then written per tile, ``NAME.1001.normals.exr``).
    out_dir : str or path, default "."
        Folder of the outputs (created if missing).
    name : str, default "bake"
        File name stem.
    settings : BakeSettings
        The settings the bake ran with (recorded in the report's ``options``).
    inputs : dict, optional
        ``{"high": path, "low": path, "cage": path}`` of the mesh files used
        (None or missing: not recorded); the report records each path and
        its SHA-256, and the depfile lists them.
    exr_half : bool, default False
        Write the EXR maps as half floats (still lossless ZIP of the halves;
        11 significant bits) instead of float32.
    miss_mask : str or path, optional
        Also write this PNG of each texel's missed-sample fraction (8-bit).
    depfile : str or path, optional
        Also write a Make depfile: every output depends on the ``inputs``.
    seconds : dict, optional
        Stages timed before the bake (e.g. ``load_high``), in seconds, for
        the report; the bake's own and ``write`` are added.
    started : float, optional
        ``time.perf_counter()`` when the work began, for the report's
        ``seconds.total`` [default: the sum of the stages].
    progress : callable, optional
        As :func:`toonbake.bake.bake`'s: ``"writing"``, and with ``done`` /
        ``total`` images written when it takes them.

    Returns
    -------
    dict
        The report written to ``NAME.bake.json`` (cli.md: ``inputs``,
        ``options``, ``faces``, ``texels``, ``rays``, ``seconds``, ...), with
        ``outputs`` naming each file by suffix.

    Every file appears or none does: they are written to temporaries and
    renamed into place at the end (:class:`toonbake.outputs.OutputSet`).
    Everything but ``seconds`` is byte-identical for the same inputs.

    Examples
    --------
    >>> import os, tempfile
    >>> from toonbake import procedural
    >>> from toonbake.bake import BakeSettings, bake
    >>> high = procedural.heightfield(lambda x, y: 0.0 * x, lambda x, y: (0.0 * x, 0.0 * y), 8)
    >>> settings = BakeSettings(size=16, max_distance=0.2)
    >>> result = bake(high, low=procedural.quad(), settings=settings)
    >>> folder = tempfile.mkdtemp()
    >>> report = write_bake(result, folder, "relief", settings=settings)
    >>> sorted(os.listdir(folder))
    ['relief.bake.json', 'relief.low.obj', 'relief.normals.exr', 'relief.normals.png']
    >>> report["texels"]["total"]
    256
    """
    from toonbake import __version__, udim
    from toonbake.bake import BakeResult, settings_dict, stage_reporter
    from toonbake.conventions import SEAM_RINGS_ATTRIBUTE
    from toonbake.imageio import write_image, write_images
    from toonbake.meshio import write_obj
    from toonbake.outputs import OutputSet, depfile_text, file_sha256, write_json
    from toonbake.tangent import write_tangents

    t0 = time.perf_counter()
    results = {None: result} if isinstance(result, BakeResult) else dict(result)
    tiles = [t for t in results if t is not None] or None
    first = next(iter(results.values()))  # the low mesh and tangents are every tile's
    stats = udim.combined_stats(results) if tiles else first.stats
    maps = tuple(first.maps)
    paths = bake_paths(out_dir, name, maps, tiles)
    seconds = dict(seconds or {})
    seconds.update(udim.combined_seconds(results) if tiles else first.seconds)
    given = {k: os.fspath(inputs[k]) for k in INPUT_NAMES if inputs and inputs.get(k) is not None}

    attrs = {
        "toonbake:kind": "atlas",
        "toonbake:encoding": "object-space normal, RGB=(N+1)/2, A=coverage",
        SEAM_RINGS_ATTRIBUTE: str(first.stats["seam_rings"]),
        "Software": f"toonbake {__version__}",
    }
    options = settings_dict(settings)
    options["max_distance"] = stats["distance"]["max"]
    options["maps"] = list(maps)
    options["exr"] = "half" if exr_half else "float"
    report = {
        "toonbake": __version__,
        "inputs": {k: {"path": p, "sha256": file_sha256(p)} for k, p in given.items()},
        "options": options,
        "outputs": {k: os.path.basename(v) for k, v in paths.items()},
    }
    report.update(stats)
    say = stage_reporter(progress)
    say("writing")
    with OutputSet() as out:
        images = []  # written together: OpenImageIO compresses them in parallel
        for tile, tile_result in results.items():
            covered = tile_result.normals[..., 3] > 0
            missed = covered & (tile_result.miss_fraction >= 1)
            prefix = f"{tile}." if tile else ""
            for map_name, pixels in tile_result.maps.items():
                info = tile_result.map_info[map_name]
                map_attrs = attrs if map_name == "normals" else {**attrs, **map_formats.attributes(map_name, info)}
                if tile:
                    map_attrs = {**map_attrs, "toonbake:udim": str(tile)}
                images.append(
                    (
                        out.reserve(paths[f"{prefix}{map_name}.exr"]),
                        pixels,
                        dict(dtype="half" if exr_half else "float", colorspace="linear", attributes=map_attrs),
                    )
                )
                if f"{prefix}{map_name}.png" in paths:
                    png = (
                        pixels
                        if map_name == "normals"
                        else map_formats.png_pixels(map_name, pixels, info, covered, missed)
                    )
                    png_dtype, png_space = map_formats.png_type(map_name)
                    images.append(
                        (
                            out.reserve(paths[f"{prefix}{map_name}.png"]),
                            png,
                            dict(dtype=png_dtype, colorspace=png_space, attributes=map_attrs),
                        )
                    )
        # The images compress on their own threads (without the GIL) while
        # this one formats the low mesh's text: 0.14 s of a 2048^2 bake's
        # writing, hidden.
        with ThreadPoolExecutor(1) as side:
            images_done = side.submit(write_images, images, done=lambda n, total: say("writing", done=n, total=total))
            source = f"baked from {os.path.basename(given['high'])}" if "high" in given else "baked"
            try:
                write_obj(
                    out.reserve(paths["low.obj"]), first.low.mesh, header=f"toonbake {__version__}: low mesh {source}"
                )
                if first.tangents is not None:
                    write_tangents(
                        out.reserve(paths["low.tangents.txt"]),
                        first.tangents,
                        comment=f"MikkTSpace tangents of {os.path.basename(paths['low.obj'])}: one line per v, tx ty tz sign (B = sign * cross(N, T))",
                    )
            finally:
                images_error = images_done.exception()  # waits; an image's error comes first, as before
                if images_error is not None:
                    raise images_error
        if miss_mask is not None:
            write_image(out.reserve(miss_mask), first.miss_fraction, dtype="uint8", colorspace="linear", format="png")
        if depfile is not None:
            targets = list(paths.values()) + ([os.fspath(miss_mask)] if miss_mask is not None else [])
            with open(out.reserve(depfile), "w", encoding="utf-8") as fh:
                fh.write(depfile_text(targets, list(given.values())))
        now = time.perf_counter()
        seconds["write"] = now - t0
        seconds["total"] = now - started if started is not None else sum(seconds.values())
        report["seconds"] = {k: round(v, 4) for k, v in seconds.items()}
        write_json(out.reserve(paths["bake.json"]), report)
    return report
