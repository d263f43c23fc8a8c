"""``toonbake shade``: the paper's cartoon shading of a normal map."""

from __future__ import annotations

import click

from toonbake_cli.options import (
    DEFAULT_LIGHT,
    VECTOR,
    Progress,
    command,
    given_lights,
    lights_option,
    line_mask_option,
    shading_options,
)
from toonbake_cli.shading import Shading, read_line_maps


@command("shade")
@click.argument("normals", metavar="NORMALS")
@click.option(
    "-o", "--output", "output", required=True, metavar="OUT", help="Output image: .png (sRGB) or .exr (linear)."
)
@lights_option(
    "Light direction in the normal map's (object) space, normalised, and its intensity I > 0 (default 1). "
    "Repeat for several lights: t = clamp(sum of I clamp(N.L)) (or of I (1 + N.L)/2 with --ndl half).",
    default_text=",".join(map(str, DEFAULT_LIGHT)),
)
@click.option(
    "--view-vector",
    type=VECTOR,
    default="0,0,1",
    show_default=True,
    metavar="X,Y,Z",
    help="Towards the viewer, for --specular and --rim: the atlas bakes the bands as seen from this one "
    "direction (0,0,1 is the front view of a y-up map; 0,-1,0 of a z-up one).",
)
@click.option(
    "--curvature",
    "curvature_path",
    metavar="MAP",
    default=None,
    help="Also draw crease lines from a curvature map (toonbake bake --maps curvature) where |2c - 1| > --curvature-threshold; with --no-edges, the only lines.",
)
@click.option(
    "--curvature-threshold",
    type=click.FloatRange(0, 1, max_open=True),
    default=0.5,
    show_default=True,
    metavar="T",
    help="Curvature map value |2c - 1| above which a texel is a crease line.",
)
@line_mask_option
@shading_options
def shade(
    normals: str,
    output: str,
    lights: tuple,
    view_vector: tuple,
    curvature_path,
    curvature_threshold,
    line_mask_path,
    quiet: bool,
    bits,
    depfile,
    print_outputs,
    **options,
) -> None:
    """Cartoon-shade a normal map NORMALS (PNG or EXR) into OUT.

    The paper's equations 1-5: Laplacian edges of the encoded normals,
    a shade ramp at N.L, an edge ramp at 1 - M, C' = C x W.
    """
    from toonbake import imageio, shade as shading
    from toonbake.outputs import OutputPlan, OutputSet

    ctx = click.get_current_context()
    if (
        curvature_path is None
        and ctx.get_parameter_source("curvature_threshold") is not click.core.ParameterSource.DEFAULT
    ):
        raise click.BadParameter("applies to --curvature, which is not given", param_hint="--curvature-threshold")
    setup = Shading.from_options(options)
    bits = imageio.shaded_bits(output, None if bits is None else int(bits), param="output")
    plan = OutputPlan(param="output")
    plan.read(normals, "the input NORMALS")
    for flag, path in {"--curvature": curvature_path, "--line-mask": line_mask_path, **setup.maps}.items():
        plan.read(path, f"the {flag} map")
    plan.write(output)
    plan.depfile(depfile)
    plan.check()
    light = given_lights(lights)
    if print_outputs:
        click.echo("\n".join(plan.outputs))
        return
    progress = Progress(quiet)
    try:
        choice, pixels, silhouette, rings = setup.read(normals, progress)
        lines = read_line_maps(pixels.shape[:2], progress, curvature=curvature_path, line_mask=line_mask_path)
        if curvature_path is not None:
            lines["curvature_threshold"] = curvature_threshold
        toon = setup.toon(setup.read_toon_maps(pixels.shape[:2], progress), view_vector)
        progress("shading")
        prepared = setup.prepare(pixels, choice, silhouette, seam_rings=rings, **lines)
        rgba = shading.shade_prepared(
            prepared, light, ramp=choice.shade, filter=setup.filter, ndl=setup.ndl, jobs=setup.jobs, **toon
        )
        progress(f"writing {output}")
        with OutputSet() as out:
            imageio.write_shaded(out.reserve(output), rgba, bits=bits)
            plan.write_depfile(out, choice.files)
    finally:
        progress.close()
    if not quiet:
        height, width = rgba.shape[:2]
        click.echo(
            f"toonbake: wrote {output} ({width} x {height}; {setup.describe(choice, silhouette, (height, width), rings)})",
            err=True,
        )
