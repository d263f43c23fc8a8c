"""``toonbake sweep``: an animated light sweep, every frame ``toonbake shade``."""

from __future__ import annotations

import functools
import os

import click

from toonbake_cli.options import (
    VECTOR,
    Progress,
    animation_options,
    command,
    given_lights,
    json_option,
    lights_option,
    line_mask_option,
    shading_options,
    up_option,
)
from toonbake_cli.shading import Shading, read_line_maps


@command("sweep")
@click.argument("normals", metavar="NORMALS")
@click.option(
    "-o",
    "--output",
    "pattern",
    required=True,
    metavar="PATTERN",
    help="Frame files with a frame field: out/rock.%04d.png.",
)
@click.option("--frames", type=click.IntRange(min=1), default=36, show_default=True, help="Number of frames.")
@click.option(
    "--elevation", type=click.FloatRange(-90, 90), default=30.0, show_default=True, help="Light elevation, degrees."
)
@click.option("--start-azimuth", type=float, default=0.0, show_default=True, help="Azimuth of frame 0, degrees.")
@up_option("The axis the light circles: +x, -x, +y, -y, +z or -z (y and z mean +y and +z).")
@animation_options(columns_help="Sheet columns [default: ceil(sqrt(frames))].")
@json_option("Sidecar [default: PATTERN's stem + .sweep.json].")
@lights_option(
    "Fixed extra lights (object space, normalised; intensity I > 0, default 1), added to the moving light "
    "(intensity 1) in every frame. Repeatable [default: none].",
)
@click.option(
    "--view-vector",
    type=VECTOR,
    default=None,
    metavar="X,Y,Z",
    help="Towards the viewer, for --specular and --rim [default: the front view for --up: 0,0,1 for y, 0,-1,0 for z; the front F of its up frame].",
)
@line_mask_option
@shading_options
def sweep(
    normals: str,
    pattern: str,
    frames: int,
    elevation: float,
    start_azimuth: float,
    up: str,
    sheet,
    columns,
    apng,
    gif,
    fps: float,
    preview_size: int,
    json_path,
    lights,
    view_vector,
    line_mask_path,
    quiet: bool,
    bits,
    depfile,
    print_outputs,
    **options,
) -> None:
    """Shade NORMALS under a light circling the up axis, one file per frame.

    Frame k lights from azimuth start + 360 k / frames at the given
    elevation; each frame equals `toonbake shade` with that light. A JSON
    sidecar lists every frame's file and light.
    """
    from toonbake import animation, imageio, shade as shading, sweep as sweeping
    from toonbake.outputs import OutputPlan, OutputSet, write_json

    setup = Shading.from_options(options)
    sweeping.check_pattern(pattern)
    bits = imageio.shaded_bits(pattern, None if bits is None else int(bits), param="pattern")
    fixed = given_lights(lights, default=None)
    view_vector = tuple(view_vector) if view_vector is not None else sweeping.front_view(up)
    lights = sweeping.sweep_lights(frames, elevation=elevation, start_azimuth=start_azimuth, up=up)
    paths = [sweeping.frame_path(pattern, light.index) for light in lights]
    json_path = json_path or sweeping.sidecar_path(pattern)
    extras = [p for p in (sheet, apng, gif) if p]
    plan = OutputPlan(param="pattern")
    plan.read(normals, "the input NORMALS")
    for flag, path in {"--line-mask": line_mask_path, **setup.maps}.items():
        plan.read(path, f"the {flag} map")
    for path in paths + [json_path] + extras:
        plan.write(path)
    plan.depfile(depfile)
    plan.check()
    if print_outputs:
        click.echo("\n".join(plan.outputs))
        return

    progress = Progress(quiet)
    try:
        choice, pixels, silhouette, rings = setup.read(normals, progress)
        lines = read_line_maps(pixels.shape[:2], progress, line_mask=line_mask_path)
        toon = setup.toon(setup.read_toon_maps(pixels.shape[:2], progress), view_vector)
        progress("preparing")
        prepared = setup.prepare(pixels, choice, silhouette, seam_rings=rings, **lines)
        factor = animation.preview_factor(prepared.shape, preview_size)
        preview = (lambda rgba: animation.downsample(rgba, factor)) if extras else None
        with OutputSet() as out:
            tmp = [out.reserve(p) for p in paths]
            progress(f"shading {frames} frames")
            small = sweeping.render_frames(
                prepared,
                lights,
                tmp,
                ramp=choice.shade,
                filter=setup.filter,
                ndl=setup.ndl,
                bits=bits,
                preview=preview,
                jobs=setup.jobs,
                fixed_lights=fixed,
                **toon,
            )
            if extras:
                progress("writing previews")
                animation.write_previews(
                    small,
                    sheet=sheet and out.reserve(sheet),
                    columns=columns,
                    sheet_bits=bits if os.path.splitext(pattern)[1].lower() == ".png" else 8,
                    apng=apng and out.reserve(apng),
                    gif=gif and out.reserve(gif),
                    fps=fps,
                )
            folder = os.path.dirname(os.path.abspath(json_path))
            relative = functools.partial(sweeping.relative_path, folder=folder)
            write_json(
                out.reserve(json_path),
                {
                    "input": plan.digest(normals),
                    "inputs": setup.map_inputs(plan),
                    "frames": sweeping.sidecar(lights, paths, relative_to=folder),
                    "sweep": {"count": frames, "elevation": elevation, "start_azimuth": start_azimuth, "up": up},
                    "shading": {
                        "ramp": choice.shade.name,
                        "ndl": setup.ndl or choice.shade.ndl,
                        "filter": setup.filter,
                        "edges": None if choice.edge is None else choice.edge.name,
                        "edge_width": setup.edge_width,
                        "edge_step": shading.resolve_edge_step(setup.edge_step, prepared.shape),
                        "seam_rings": 0 if silhouette else rings,
                        "despeckle": setup.despeckle,
                        "merge_lines": setup.merge_lines,
                        "line_mask": line_mask_path,
                        "silhouette": silhouette,
                        "bits": bits,
                        "toon": setup.toon_record(fixed, view_vector),
                    },
                    "previews": {
                        "sheet": relative(sheet),
                        "columns": animation.sheet_layout(frames, columns)[0] if sheet else None,
                        "apng": relative(apng),
                        "gif": relative(gif),
                        "fps": fps if (apng or gif) else None,
                        "preview_factor": factor if extras else None,
                    },
                },
            )
            plan.write_depfile(out, choice.files)
    finally:
        progress.close()
    if not quiet:
        height, width = prepared.shape
        click.echo(
            f"toonbake: wrote {frames} frames {pattern} ({width} x {height}; {setup.describe(choice, silhouette, prepared.shape, rings)})",
            err=True,
        )
