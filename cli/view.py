"""``toonbake view LOW -o FILE.html``: one self-contained HTML page showing
the low mesh shaded live (WebGL2) with its normal map, ramps and outlines."""

from __future__ import annotations

import os

import click

from toonbake_cli.options import (
    DEFAULT_LIGHT,
    Progress,
    camera_options,
    command,
    default_light,
    given_lights,
    lights_option,
    line_options,
    shading_options,
)
from toonbake_cli.shading import Shading

BUILTIN_RAMPS = ("two-tone", "three-tone", "cool-warm")


@command("view")
@click.argument("low", type=click.Path(dir_okay=False))
@click.option("-o", "--output", required=True, metavar="FILE.html", help="The page to write (.html).")
@click.option(
    "--normal-map",
    metavar="MAP",
    default=None,
    help="The bake's normal map, shaded per fragment by the shipped toon.glsl (eqs. 1-5, see --sampling) [default: the mesh's own normals through the lights and the toon controls, no map edges].",
)
@lights_option(
    "Light X,Y,Z with an optional intensity I, as `preview --light`; repeat for up to 4 lights (the page's sliders and shift-drag move the first).",
    default_text=",".join(map(str, DEFAULT_LIGHT)) + " in the --up frame (right, up, front): 0.3,-1,0.6 for z",
)
@camera_options(page=True)
@line_options(page=True)
@click.option("--title", default=None, help="The page's title [default: the mesh's file name].")
@click.option(
    "--sampling",
    type=click.Choice(["smooth", "texel"]),
    default="smooth",
    show_default=True,
    help="smooth: eqs. 1-5 per fragment on bilinear taps of the map, as `preview --shading fragment` (smooth bands and lines when magnified); texel: at the texel under the fragment, as `shade` (texel steps).",
)
@shading_options
def view(
    low,
    output,
    normal_map,
    lights,
    light_space,
    view,
    up,
    size,
    projection,
    fov,
    margin,
    background,
    crease_angle,
    outline_width,
    outline_color,
    no_outline,
    crease_lines,
    title,
    sampling,
    quiet,
    bits,
    depfile,
    print_outputs,
    **options,
):
    """Write FILE.html: the low mesh LOW (NAME.low.obj) shaded live by the
    paper's fragment program in WebGL2, with orbit (drag), zoom (wheel),
    the light on shift-drag and sliders, a picker of the --ramp ramps
    (repeat --ramp; default the built-ins), toggles for the edges, the
    outlines and the crease lines. One file, no network: it works from file://.

    --view, --size, --projection, --fov, --margin, --up and --light set the
    first frame exactly as `toonbake preview` frames it.
    """
    if os.path.splitext(output)[1].lower() not in (".html", ".htm"):
        raise click.BadParameter(f"{output}: must end in .html", param_hint="-o")
    if bits is not None:
        raise click.BadParameter("a page has no bit depth", param_hint="--bits")
    names = list(options["ramp"])
    explicit = bool(names)
    names = names or ["two-tone"]
    options = dict(options, ramp=names[0])
    setup = Shading.from_options(options)
    if not normal_map:
        for option, path in setup.maps.items():
            if path:
                raise click.BadParameter("needs --normal-map MAP (it is sampled at the map's UVs)", param_hint=option)
    from toonbake.outputs import OutputPlan

    plan = OutputPlan(param="output")
    for path in [low, normal_map, *setup.map_files]:
        plan.read(path)
    plan.write(output)
    plan.depfile(depfile)
    plan.check()
    if print_outputs:
        click.echo("\n".join(plan.outputs))
        return

    from toonbake import preview as pv, ramps as ramp_module, viewer
    from toonbake.geometry import shading_normals
    from toonbake.meshio import load_mesh
    from toonbake.outputs import OutputSet

    progress = Progress(quiet)
    try:
        progress(f"loading {low}")
        mesh = load_mesh(low)
        if normal_map:
            pv.require_uvs(mesh, low)
            choice, pixels, silhouette, seam_rings = setup.read(normal_map, progress)
            toon_maps = setup.read_toon_maps(pixels.shape[:2], progress)
        else:
            toon_maps = {}
            choice, pixels, silhouette, seam_rings = setup.choose_ramps(progress), None, False, 0
        shade_ramps, files = [choice.shade], list(choice.files)
        for name in names[1:] if explicit else [n for n in BUILTIN_RAMPS if n != names[0]]:
            more = ramp_module.choose(name, base_color=setup.base_color, no_edges=True)
            shade_ramps.append(more.shade)
            files += [f for f in more.files if f not in files]
        style = setup.style(choice, seam_rings)
        lines = pv.Lines(
            width=outline_width,
            color=outline_color or (0.0, 0.0, 0.0),
            outline=not no_outline,
            creases=crease_lines,
            crease_angle=crease_angle,
        )
        sphere = pv.framing_sphere(mesh)
        camera = pv.make_camera(
            view, sphere, width=size[0], height=size[1], up=up, projection=projection, fov=fov, margin=margin
        )
        # View-space lights turn with the first camera; intensities stay.
        first_lights = [
            tuple(camera.to_object(l[:3])) + tuple(l[3:]) if light_space == "view" else tuple(l)
            for l in given_lights(lights, default=DEFAULT_LIGHT if light_space == "view" else default_light(up))
        ]
        progress("building the page")
        page = viewer.build_page(
            mesh,
            camera,
            style,
            first_lights,
            ramps=shade_ramps,
            toon=setup.toon(toon_maps),
            corner_normals=shading_normals(mesh.vertices, mesh.faces, mesh.normals, crease_angle),
            normal_map=pixels,
            silhouette=silhouette,
            lines=lines,
            background=background,
            up=up,
            title=title or os.path.basename(low),
            sampling=sampling,
        )
        with OutputSet() as out:
            with open(out.reserve(output), "w", encoding="utf-8", newline="\n") as fh:
                fh.write(page.html)
            plan.write_depfile(out, files)
    finally:
        progress.close()
    if not quiet:
        click.echo(
            f"toonbake: wrote {output} ({page.summary['bytes'] / 1e6:.2f} MB, {size[0]} x {size[1]}, {len(shade_ramps)} ramps)",
            err=True,
        )


# `shading_options` declares --ramp once; the viewer's picker takes several.
view.params = [
    click.Option(
        ["--ramp"],
        multiple=True,
        metavar="NAME|FILE",
        help="A shade ramp for the picker (repeatable; the first is shown): two-tone, three-tone, cool-warm or an image, as `shade --ramp` [default: the three built-ins].",
    )
    if p.name == "ramp"
    else p
    for p in view.params
]
