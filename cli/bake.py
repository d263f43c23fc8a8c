"""``toonbake bake HIGH``: object-space normal map of HIGH on a low mesh."""

from __future__ import annotations

import functools
import os
import re
import time

import click
import numpy as np

from toonbake.maps import maps_help
from toonbake_cli.options import (
    Progress,
    command,
    common_options,
    crease_angle_option,
    depfile_option,
    flag_for,
    max_memory_option,
    print_outputs_option,
    samples_option,
    threads_option,
)


class DistanceType(click.ParamType):
    """A length in mesh units, or ``N%`` of the high mesh's bounding-box diagonal."""

    name = "D|N%"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        text = str(value).strip()
        match = re.fullmatch(r"([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)(%?)", text)
        if not match or float(match.group(1)) <= 0:
            self.fail(
                f"{value!r} is not a positive distance (e.g. 0.05) or percentage of the diagonal (e.g. 4%)", param, ctx
            )
        return (float(match.group(1)) / (100.0 if match.group(2) else 1.0), bool(match.group(2)))


class FractionType(click.ParamType):
    """``0.01`` or ``1%`` -> 0.01, within [0, 1]."""

    name = "F|N%"

    def convert(self, value, param, ctx):
        if isinstance(value, float):
            return value
        text = str(value).strip()
        try:
            f = float(text[:-1]) / 100.0 if text.endswith("%") else float(text)
        except ValueError:
            self.fail(f"{value!r} is not a fraction (0.01) or percentage (1%)", param, ctx)
        if not 0.0 <= f <= 1.0:
            self.fail(f"{value!r} is not between 0 and 1 (0% and 100%)", param, ctx)
        return f


class RadiusType(DistanceType):
    """``auto``, a length in mesh units, or ``N%`` of the diagonal."""

    name = "auto|R|N%"

    def convert(self, value, param, ctx):
        if value is None or (isinstance(value, str) and value.strip().lower() == "auto"):
            return None
        return super().convert(value, param, ctx)


class MapsType(click.ParamType):
    """``normals,tangent,ao`` -> the maps, in toonbake.maps.MAP_NAMES order."""

    name = "LIST"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        from toonbake.errors import OptionError
        from toonbake.maps import parse_maps

        try:
            return parse_maps(str(value))
        except OptionError as exc:
            self.fail(exc.detail, param, ctx)


#: Warn when more than this fraction of the covered texels face into the low surface.
BACKFACING_WARN = 0.001
#: HIGH files from this size on (an OBJ of ~100k faces) have --low rasterised
#: beside their loading (toonbake.bake.start_low); smaller ones load too fast to hide it.
EARLY_LOW_BYTES = 4 << 20
#: The options that only mean something for one map.
MAP_OPTIONS = {"green": "tangent", "ao_rays": "ao", "ao_distance": "ao", "curvature_radius": "curvature"}


def _stem(high: str, name: str | None) -> str:
    """--name, or HIGH's file stem."""
    return name or os.path.splitext(os.path.basename(high))[0]


def _charts(value):
    """--charts: a preset name, or a cost (returned as a float)."""
    from toonbake.unwrap import CHART_PRESETS, chart_options

    try:
        chart_options(value)
    except ValueError as error:
        raise click.BadParameter(str(error), param_hint="--charts") from None
    return value if value in CHART_PRESETS else float(value)


@command()
@click.argument("high", type=click.Path(dir_okay=False))
@click.option(
    "--low",
    "low_path",
    type=click.Path(dir_okay=False),
    help="Bake onto this low mesh (its UVs are kept; unwrapped if it has none).",
)
@click.option(
    "--match",
    type=click.Choice(["names"]),
    help="Pair the objects of --low with HIGH's by name (OBJ o/g, glTF/FBX/DAE nodes; _low/_lo/_high/_hi suffixes and case ignored): "
    "each low object's rays hit only its own high objects. Objects without a partner are an error.",
)
@click.option(
    "--split",
    type=click.Choice(["objects"]),
    help="Without --low: decimate and unwrap each object of HIGH on its own (the face budget shared by face count), "
    "pack all into one atlas, and bake each against itself only.",
)
@click.option(
    "--cage",
    "cage_path",
    type=click.Path(dir_okay=False),
    help="Cast rays from this cage (the low mesh with moved vertices) towards the low surface.",
)
@click.option(
    "--faces",
    type=click.IntRange(min=1),
    help="Decimate HIGH to this many faces [default: 5% of HIGH, within 500..8000].",
)
@click.option(
    "--decimator",
    type=click.Choice(["fast-simplification", "meshoptimizer"]),
    default="fast-simplification",
    show_default=True,
    help="Quadric decimation of HIGH (no --low): meshoptimizer is 3-4x faster and closer to large sculpts "
    "(bench/bench_decimate.py), fast-simplification keeps small CAD features better.",
)
@click.option(
    "--ratio",
    type=click.FloatRange(0, 1, min_open=True, max_open=True),
    help="Decimate HIGH to this fraction of its faces.",
)
@click.option(
    "--size",
    type=click.IntRange(min=1, max=65536),
    default=1024,
    show_default=True,
    help="Map width and height in texels.",
)
@samples_option("Stratified samples per texel (anti-aliasing).")
@click.option(
    "--padding",
    type=click.IntRange(min=0, max=1024),
    default=8,
    show_default=True,
    help="Texels of gutter padding around the charts.",
)
@click.option(
    "--seam-rings",
    type=click.IntRange(min=0, max=64),
    default=None,
    metavar="N",
    help="Rings of gutter holding the surface continued across each chart's border, so lines see the seam "
    "(at most --padding; 0: plain padding) [default: max(2, ceil(size/1024))].",
)
@click.option(
    "--max-distance",
    type=DistanceType(),
    default="4%",
    show_default=True,
    help="Ray search distance each side of the low surface: mesh units, or N% of HIGH's bounding-box diagonal.",
)
@click.option(
    "--max-miss",
    type=FractionType(),
    default="1%",
    show_default=True,
    help="Fail if more texel samples than this find no surface.",
)
@click.option(
    "--allow-misses",
    is_flag=True,
    help="Write the map even past --max-miss (missed texels are filled from neighbours).",
)
@click.option(
    "--allow-overlap",
    is_flag=True,
    help="Bake a --low whose faces share UV space (mirrored halves): where faces overlap, the face first in the file wins "
    "(all maps, tangent too). Without it, UVs overlapping on more than 0.1% of the covered texels are an error.",
)
@click.option(
    "--miss-mask", type=click.Path(dir_okay=False), help="Also write a PNG of each texel's missed-sample fraction."
)
@crease_angle_option(
    "Where normals are computed (HIGH without normals; chart seams), faces meeting at more than this many degrees are not smoothed together."
)
@click.option(
    "--charts",
    default="auto",
    show_default=True,
    callback=lambda ctx, param, value: _charts(value),
    help="Unwrapping (no UVs in the low mesh): auto (xatlas's charts merged while they unfold with Sander L2 stretch <= 1.1, down to half as many, packed by toonbake's own packer: on the shared scans at bake's face counts half the charts at +0.3 to +10 points of map coverage, for 1-3x xatlas's unwrap time), xatlas (its defaults and packer), grown (10-45% fewer charts on scans, more UV stretch), fewer (tries more chart options, slower), or a number: xatlas's chart max_cost (larger: fewer charts). Creases are seams whichever.",
)
@click.option(
    "--out-dir",
    type=click.Path(file_okay=False),
    default=".",
    show_default=True,
    help="Folder for the outputs (created if missing).",
)
@click.option("--name", help="Output name stem [default: HIGH's file stem].")
@threads_option
@max_memory_option("a bake")
@click.option("--maps", "maps", type=MapsType(), default="normals", show_default=True, help=maps_help())
@click.option(
    "--exr-half",
    is_flag=True,
    help="Write the EXR maps as half floats (lossless ZIP still; about 3x faster to write and much smaller, 11 bits of precision).",
)
@click.option(
    "--green",
    type=click.Choice(["up", "down"]),
    default="up",
    show_default=True,
    help="Tangent map: green channel up (OpenGL, Blender, Unity, glTF) or down (DirectX, Unreal).",
)
@click.option(
    "--ao-rays",
    type=click.IntRange(min=1, max=4096),
    default=64,
    show_default=True,
    help="AO map: occlusion rays per sample (cosine-weighted, stratified).",
)
@click.option(
    "--ao-distance",
    type=DistanceType(),
    default="10%",
    show_default=True,
    help="AO map: how far occluders count: mesh units, or N% of HIGH's bounding-box diagonal.",
)
@click.option(
    "--curvature-radius",
    type=RadiusType(),
    default="auto",
    show_default=True,
    help="Curvature map: radius of curvature (mesh units or N%) that maps to 0 and 1; auto: the 99th percentile of |H|.",
)
@depfile_option()
@print_outputs_option()
@common_options
def bake(
    high,
    low_path,
    match,
    split,
    cage_path,
    faces,
    decimator,
    ratio,
    size,
    samples,
    padding,
    seam_rings,
    max_distance,
    max_miss,
    allow_misses,
    allow_overlap,
    miss_mask,
    crease_angle,
    charts,
    out_dir,
    name,
    threads,
    max_memory,
    maps,
    exr_half,
    green,
    ao_rays,
    ao_distance,
    curvature_radius,
    depfile,
    print_outputs,
    quiet,
):
    """Bake an object-space normal map of HIGH onto a low-poly mesh.

    Without --low, HIGH is simplified by quadric decimation and unwrapped with
    xatlas. Writes NAME.normals.exr, NAME.normals.png (16-bit), NAME.low.obj
    and NAME.bake.json into --out-dir. RGB = (N+1)/2 in HIGH's own axes;
    alpha = coverage.

    --maps adds maps from the same samples and hits, each as NAME.MAP.exr
    (linear float) and NAME.MAP.png (16-bit): tangent (MikkTSpace; also
    writes NAME.low.tangents.txt), ao, curvature, height, position (EXR
    only), albedo (HIGH's texture or vertex colours; the PNG 8-bit sRGB,
    for shade --albedo), and the diagnostics misses and distance.
    """
    ctx = click.get_current_context()
    for option, needs in MAP_OPTIONS.items():
        if ctx.get_parameter_source(option) is not click.core.ParameterSource.DEFAULT and needs not in maps:
            raise click.BadParameter(
                f"applies to the {needs} map, which --maps does not ask for", param_hint=flag_for(ctx.command, option)
            )
    if low_path and (faces is not None or ratio is not None):
        raise click.BadParameter(
            "--faces and --ratio decimate HIGH; they do not apply with --low", param_hint="--faces/--ratio"
        )
    if faces is not None and ratio is not None:
        raise click.BadParameter("give --faces or --ratio, not both", param_hint="--faces/--ratio")
    if match and not low_path:
        raise click.BadParameter("pairs the objects of --low with HIGH's; give --low", param_hint="--match")
    if split and low_path:
        raise click.BadParameter(
            "decimates and unwraps HIGH's objects; it does not apply with --low (use --match names)",
            param_hint="--split",
        )
    if name is not None and (not name or os.sep in name or name in (".", "..")):
        raise click.BadParameter(f"{name!r} is not a file name stem", param_hint="--name")

    from toonbake.bakefiles import bake_paths
    from toonbake.outputs import OutputPlan

    stem = _stem(high, name)

    def plan_for(tiles):
        plan = OutputPlan(param="out_dir")
        for path, what in ((high, "the input HIGH"), (low_path, "the --low mesh"), (cage_path, "the --cage mesh")):
            plan.read(path, what)
        for path in bake_paths(out_dir, stem, maps, tiles).values():
            plan.write(path)
        plan.write(miss_mask)
        plan.depfile(depfile)
        plan.check()
        return plan

    if print_outputs:
        # The tiles are --low's; a Makefile may ask before it is made: then
        # the names of the one-map bake (a tiled --low is a hand-made file).
        tiles = _udim_tiles(low_path, miss_mask) if low_path and os.path.isfile(low_path) else None
        click.echo("\n".join(plan_for(tiles).outputs))
        return
    plan_for(None)

    from toonbake.bake import BakeSettings, bake as run_bake
    from toonbake.bakefiles import write_bake
    from toonbake.errors import BakeError
    from toonbake.meshio import load_mesh

    distance, relative = max_distance
    ao_length, ao_relative = ao_distance
    settings = BakeSettings(
        size=size,
        samples=samples,
        padding=padding,
        seam_rings=seam_rings,
        max_distance=None if relative else distance,
        max_distance_fraction=distance if relative else 0.0,
        max_miss=max_miss,
        allow_misses=allow_misses,
        allow_overlap=allow_overlap,
        faces=faces,
        ratio=ratio,
        crease_angle=crease_angle,
        charts=charts,
        threads=threads,
        max_memory=max_memory,
        maps=maps,
        green=green,
        ao_rays=ao_rays,
        ao_distance=None if ao_relative else ao_length,
        ao_distance_fraction=ao_length if ao_relative else 0.0,
        curvature_radius=curvature_radius[0] if curvature_radius and not curvature_radius[1] else None,
        curvature_radius_fraction=curvature_radius[0] if curvature_radius and curvature_radius[1] else None,
        match=match,
        split=split,
        decimator=decimator,
    )
    progress = Progress(quiet)
    t_total = time.perf_counter()
    seconds = {}
    t0 = time.perf_counter()
    progress("loading meshes")
    # A large bake onto a given low mesh rasterises it in a process of its
    # own from now on, on the core the high mesh's loading leaves idle.
    started = None
    if low_path and not cage_path and os.path.getsize(high) >= EARLY_LOW_BYTES:
        from toonbake.bake import start_low

        started = start_low(functools.partial(load_mesh, low_path), settings)
        if started is not None:
            ctx.call_on_close(started.cancel)  # a failure before the bake takes it ends it (a no-op after)
    high_mesh = load_mesh(high)
    if "albedo" in maps:
        from toonbake.albedo import require_colour

        require_colour(high_mesh, high)  # before the bake, naming the file
    seconds["load_high"] = time.perf_counter() - t0
    low_mesh = cage_mesh = None
    tiles = None
    if low_path:
        t0 = time.perf_counter()
        low_mesh = load_mesh(low_path)
        seconds["load_low"] = time.perf_counter() - t0
        tiles = _udim_tiles(low_path, miss_mask, low_mesh)
        if tiles:
            plan_for(tiles)
            if started is not None:
                started.cancel()  # the tiles are baked one by one
                started = None
    if match:
        from toonbake.groups import check_names

        check_names(low_mesh, high_mesh)  # before the bake: it lists every object without a partner
    if cage_path:
        cage_mesh = load_mesh(cage_path)
    try:
        if tiles:
            from toonbake import udim

            results = udim.bake_tiles(high_mesh, low=low_mesh, cage=cage_mesh, settings=settings, progress=progress)
        else:
            results = run_bake(
                high_mesh, low=low_mesh, cage=cage_mesh, settings=settings, progress=progress, started=started
            )
    except BakeError as exc:
        if low_path and str(exc).startswith("--low: "):  # the library knows the option, not the file
            raise BakeError(f"--low {low_path}: {str(exc)[7:]}") from None
        raise
    finally:
        progress.close()

    try:
        report = write_bake(
            results,
            out_dir,
            stem,
            settings=settings,
            inputs={"high": high, "low": low_path, "cage": cage_path},
            miss_mask=miss_mask,
            depfile=depfile,
            seconds=seconds,
            started=t_total,
            exr_half=exr_half,
            progress=progress,
        )
    finally:
        progress.close()
    if not quiet:
        _summary(
            report,
            size,
            maps,
            tiles,
            os.path.join(out_dir, report["outputs"][f"{tiles[0]}.{maps[0]}.exr" if tiles else f"{maps[0]}.exr"]),
        )


def _summary(s: dict, size: int, maps, tiles, first: str) -> None:
    """The bake's stderr lines: a warning when many texels face into the
    low surface, then what was baked."""
    backfacing, covered_texels = s["texels"]["backfacing"], s["texels"]["covered"]
    if backfacing > BACKFACING_WARN * covered_texels:
        click.echo(
            f"toonbake: warning: {backfacing} of {covered_texels} covered texels ({100 * backfacing / covered_texels:.2f}%) "
            f"have a normal facing into the low surface ({s['samples']['wrong_side']} samples found only the back of the high surface); "
            "a --cage or a larger --max-distance may reach its front",
            err=True,
        )
    seconds = s["seconds"]
    more = f", maps {','.join(maps)}" if maps != ("normals",) else ""
    if tiles:
        more = f", UDIM tiles {','.join(map(str, tiles))}" + more
    if "ao" in maps and seconds.get("map_ao"):
        more += f", AO {s['ao']['rays_cast'] / seconds['map_ao'] / 1e6:.2f} Mrays/s"
    click.echo(
        f"toonbake: baked {first} ({size}x{size}, {s['faces']['low']} low faces, "
        f"{100 * s['atlas']['coverage']:.1f}% covered, {s['samples']['missed']} of {s['samples']['total']} samples missed{more}) "
        f"in {seconds['total']:.1f} s",
        err=True,
    )


def _udim_tiles(low_path, miss_mask, low_mesh=None):
    """The UDIM tiles the faces of --low use (sorted), or None when they all
    lie in tile 1001 (the plain one-map bake) or it has no UVs. Out-of-range
    UVs are a MeshError naming --low."""
    from toonbake.meshio import load_mesh
    from toonbake.udim import face_tiles, is_tiled

    mesh = low_mesh if low_mesh is not None else load_mesh(low_path)
    if mesh.uvs is None:
        return None
    tiles = face_tiles(mesh.uvs, mesh.faces, what=f"--low {low_path}")
    if not is_tiled(tiles):
        return None
    if miss_mask:
        raise click.BadParameter(
            "writes one map; with UDIM tiles use --maps misses (one map per tile)", param_hint="--miss-mask"
        )
    return [int(t) for t in np.unique(tiles)]
