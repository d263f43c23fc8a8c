"""``toonbake preview LOW -o OUT``: the low mesh rendered with its toon atlas
or its normal map shaded live, from an orbit camera; turntables, a
comparison with the high mesh and a labelled contact sheet."""

from __future__ import annotations

import os
import re

import click

from toonbake_cli.options import (
    DEFAULT_LIGHT,
    Progress,
    animation_options,
    camera_options,
    command,
    default_light,
    extension_check,
    given_lights,
    json_option,
    lights_option,
    line_options,
    max_memory_option,
    samples_option,
    shading_options,
)
from toonbake_cli.shading import Shading

_FRAME_FIELD = re.compile(r"%(?!%)0?\d*d")


def sidecar_path(output: str, turntable: int | None) -> str:
    """The default JSON sidecar: OUT with ``.json`` for its extension, or for
    a turntable the pattern's stem (as sweep names its sidecar) + ``.preview.json``."""
    if turntable:
        from toonbake.sweep import sidecar_path as sweep_sidecar

        return sweep_sidecar(output)[: -len(".sweep.json")] + ".preview.json"
    return os.path.splitext(output)[0] + ".json"


def shading_lights(lights) -> list[dict]:
    """A frame's lights for the sidecar: direction and intensity each."""
    from toonbake.shade import light_list

    directions, intensities = light_list(lights)
    return [{"direction": [float(c) for c in d], "intensity": float(i)} for d, i in zip(directions, intensities)]


def _label(path: str) -> str:
    return os.path.basename(path)


@command("preview")
@click.argument("low", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    required=True,
    metavar="OUT",
    help="Image: .png (sRGB) or .exr (linear); with --turntable a frame PATTERN like out/rock.%04d.png.",
)
@click.option(
    "--texture",
    "textures",
    multiple=True,
    metavar="TOON.png",
    help="Texture the mesh with this toon atlas (as `shade` writes it). Repeat for more variants in the contact sheet; OUT shows the first.",
)
@click.option(
    "--normal-map",
    metavar="MAP",
    default=None,
    help="The bake's normal map: shaded live exactly as `shade` would (without --texture), and the normals --compare measures.",
)
@lights_option(
    "Light direction (and intensity I > 0, default 1) for live shading, as `shade --light`; repeatable",
    default_text=f"{','.join(map(str, DEFAULT_LIGHT))} in the --up frame (right, up, front): 0.3,-1,0.6 for z",
)
@camera_options()
@samples_option("Rays per pixel (anti-aliasing).", maximum=64)
@click.option(
    "--compare",
    "high",
    type=click.Path(dir_okay=False),
    default=None,
    metavar="HIGH",
    help="Render HIGH beside it, shaded alike from its own normals, and report the mean angle between the two renders' normals.",
)
@click.option(
    "--difference",
    metavar="FILE.png",
    default=None,
    callback=extension_check(".png"),
    help="With --compare: also write the per-pixel angle as a heat map (white 0 to red at --difference-max).",
)
@click.option(
    "--difference-max",
    type=click.FloatRange(0, min_open=True),
    default=10.0,
    show_default=True,
    help="Degrees shown full red in --difference.",
)
@click.option(
    "--turntable",
    type=click.IntRange(min=1),
    default=None,
    metavar="N",
    help="N frames around the up axis (azimuth AZ + 360 k / N), files named by the -o PATTERN.",
)
@animation_options(
    needs="--turntable", columns_help="Columns of --sheet and --contact-sheet [default: ceil(sqrt(count))]."
)
@click.option(
    "--contact-sheet",
    metavar="FILE.png",
    default=None,
    callback=extension_check(".png"),
    help="High, low with the normal map, and each --texture in one labelled image (the --view).",
)
@json_option("Sidecar [default: OUT with .json, or PATTERN's stem + .preview.json].")
@click.option(
    "--shading",
    "shading_mode",
    type=click.Choice(["fragment", "atlas"]),
    default="fragment",
    show_default=True,
    help="fragment: the paper's eqs. 1-5 per screen sample (band edges smooth at any magnification); atlas: shade the whole map as `shade` does, then texture the mesh with it.",
)
@line_options()
@max_memory_option("a render")
@shading_options
def preview(
    low,
    output,
    textures,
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
    samples,
    high,
    crease_angle,
    difference,
    difference_max,
    turntable,
    sheet,
    columns,
    apng,
    gif,
    fps,
    preview_size,
    contact_sheet,
    json_path,
    shading_mode,
    outline_width,
    outline_color,
    no_outline,
    crease_lines,
    max_memory,
    quiet,
    bits,
    depfile,
    print_outputs,
    **options,
):
    """Render the low mesh LOW (NAME.low.obj) textured with a toon atlas, or
    with its normal map shaded live, from an orbit camera.

    Live shading runs the paper's equations per screen sample (--shading
    fragment), or shades the normal map in memory exactly as `toonbake
    shade` does and textures the mesh with the result (--shading atlas);
    the same ramps, light and edge options either way. Outlines come from
    the rendered depth, normal and coverage buffers. Primary rays through Embree; bilinear texture lookups. Without
    --texture and --normal-map the mesh's own normals are shaded (what the
    bake adds is then missing). A JSON sidecar records the camera, the
    inputs and, with --compare, the similarity figure (also printed on
    stderr unless --quiet).
    """
    from toonbake import animation, imageio, sweep as sweeping
    from toonbake.outputs import OutputPlan

    setup = Shading.from_options(options)
    # The default light is in the up frame, so it lights the front from
    # above whatever the up axis; with --light-space view it is already in
    # the camera's frame, which turns with the up axis.
    light = given_lights(lights, default=DEFAULT_LIGHT if light_space == "view" else default_light(up))
    width, height = size
    if turntable:
        sweeping.check_pattern(output, param="output")
    elif _FRAME_FIELD.search(output.replace("%%", "")):
        raise click.BadParameter(f"{output!r} has a frame field; give --turntable N for frames", param_hint="-o")
    bits = imageio.shaded_bits(output, None if bits is None else int(bits), param="output")
    if not turntable:
        for option, path in (("--sheet", sheet), ("--apng", apng), ("--gif", gif)):
            if path:
                raise click.BadParameter("needs --turntable N", param_hint=option)
    if difference and not high:
        raise click.BadParameter("needs --compare HIGH", param_hint="--difference")

    frames = turntable or 1
    frame_paths = [sweeping.frame_path(output, k) for k in range(frames)] if turntable else [output]
    json_path = json_path or sidecar_path(output, turntable)
    extras = [p for p in (sheet, apng, gif, contact_sheet, difference) if p]
    plan = OutputPlan(param="output")
    for path in [low, *textures, normal_map, high, *setup.map_files]:
        plan.read(path)
    for path in frame_paths + [json_path] + extras:
        plan.write(path)
    plan.depfile(depfile)
    plan.check()
    if print_outputs:
        click.echo("\n".join(plan.outputs))
        return

    from toonbake import __version__, preview as pv
    from toonbake.meshio import load_mesh
    from toonbake.outputs import OutputSet, write_json

    panels = 2 if high else 1
    pv.check_budget(width * panels, height, samples, panels=1 + len(textures), max_memory=max_memory)
    progress = Progress(quiet)
    try:
        progress(f"loading {low}")
        low_mesh = load_mesh(low)
        if textures or normal_map:
            pv.require_uvs(low_mesh, low)
        high_mesh = None
        if high:
            progress(f"loading {high}")
            high_mesh = load_mesh(high)
        atlases = []
        for path in textures:
            progress(f"reading {path}")
            atlases.append(pv.load_texture(path))
        if normal_map:
            choice, map_pixels, silhouette, seam_rings = setup.read(normal_map, progress)
        else:
            choice, map_pixels, silhouette, seam_rings = setup.choose_ramps(progress), None, False, 0
        style = setup.style(
            choice,
            seam_rings,
            **setup.toon(),
            # Textures in UV space, sampled at each fragment: any size.
            albedo=None if setup.albedo is None else imageio.read_albedo(setup.albedo, None),
            occlusion=None if setup.occlusion is None else imageio.read_occlusion(setup.occlusion, None),
        )
        lines = pv.Lines(
            width=outline_width,
            color=outline_color or (0.0, 0.0, 0.0),
            outline=not no_outline,
            creases=crease_lines,
            crease_angle=crease_angle,
        )
        fragment = shading_mode == "fragment"
        prepared = grown = None
        if map_pixels is not None:
            if fragment:
                grown = pv.grown_weight(map_pixels, style, silhouette=silhouette)
            else:
                prepared = style.prepare(map_pixels, silhouette=silhouette)

        def shade_mesh(scene, camera, frame_light, surface):
            if fragment:
                return pv.render_fragment(scene, camera, style, frame_light, surface=surface, lines=lines)
            return pv.render_normals(scene, camera, style, frame_light, surface=surface, lines=lines)

        progress("uploading meshes to Embree")
        low_scene = pv.MeshScene(low_mesh, crease_angle=crease_angle, threads=setup.jobs)
        high_scene = (
            pv.MeshScene(high_mesh, crease_angle=crease_angle, threads=setup.jobs) if high_mesh is not None else None
        )
        sphere = pv.framing_sphere(*[m for m in (low_mesh, high_mesh) if m is not None])
        views = pv.turntable_views(view, frames, up=up)
        factor = animation.preview_factor((height, width * panels), preview_size)
        want_previews = bool(sheet or apng or gif)
        primary = "texture" if textures else ("normal map" if normal_map else "mesh normals")
        small, records, comparisons = [], [], []
        sheet_panels = None
        difference_pixels = None
        with OutputSet() as out:
            tmp_frames = [out.reserve(p) for p in frame_paths]
            for k, frame_view in enumerate(views):
                progress(f"rendering frame {k + 1} of {frames}" if turntable else "rendering")
                camera = pv.make_camera(
                    frame_view, sphere, width=width, height=height, up=up, projection=projection, fov=fov, margin=margin
                )
                frame_light = (
                    [tuple(camera.to_object(one[:3])) + tuple(one[3:]) for one in light]
                    if light_space == "view"
                    else list(light)
                )
                surface = low_scene.trace(camera, samples=samples)
                live = None
                if map_pixels is not None and (not textures or (contact_sheet and k == 0)):
                    if fragment:
                        live = pv.render_fragment(
                            low_scene,
                            camera,
                            style,
                            frame_light,
                            normal_map=map_pixels,
                            silhouette=silhouette,
                            surface=surface,
                            lines=lines,
                            grown=grown,
                        )
                    else:
                        live = pv.render_texture(
                            low_scene,
                            camera,
                            style.shade(prepared, frame_light, view=tuple(camera.frame.direction)),
                            normal_map=map_pixels,
                            surface=surface,
                            lines=lines,
                        )
                if textures:
                    low_render = pv.render_texture(
                        low_scene, camera, atlases[0], normal_map=map_pixels, surface=surface, lines=lines
                    )
                elif live is not None:
                    low_render = live
                else:
                    low_render = shade_mesh(low_scene, camera, frame_light, surface)
                images = [low_render.rgba]
                record = {
                    "index": k,
                    "file": sweeping.relative_path(frame_paths[k], os.path.dirname(os.path.abspath(json_path))),
                    "light": [float(x) for x in frame_light[0][:3]],
                    "lights": shading_lights(frame_light),
                    "camera": camera.as_dict(),
                }
                high_render = None
                if high_scene is not None:
                    high_render = shade_mesh(high_scene, camera, frame_light, high_scene.trace(camera, samples=samples))
                    images.append(high_render.rgba)
                    comparison = pv.compare(low_render, high_render)
                    comparisons.append(comparison)
                    record["compare"] = comparison.summary()
                    if k == 0 and difference:
                        difference_pixels = pv.difference_image(comparison.angles, difference_max)
                frame = pv.composite(pv.side_by_side(images), background)
                imageio.write_shaded(tmp_frames[k], frame, bits=bits)
                if want_previews:
                    small.append(animation.downsample(frame, factor))
                records.append(record)
                if k == 0 and contact_sheet:
                    sheet_panels = []
                    if high_render is not None:
                        sheet_panels.append((f"high: {_label(high)}", high_render.rgba))
                    if live is not None:
                        sheet_panels.append((f"low + normal map ({choice.shade.name})", live.rgba))
                    for path, atlas_pixels in zip(textures, atlases):
                        render = (
                            low_render
                            if path == textures[0]
                            else pv.render_texture(low_scene, camera, atlas_pixels, surface=surface, lines=lines)
                        )
                        sheet_panels.append((_label(path), render.rgba))
                    if live is None and not textures:
                        sheet_panels.append((f"low: mesh normals ({choice.shade.name})", low_render.rgba))

            if want_previews:
                progress("writing previews")
                animation.write_previews(
                    small,
                    sheet=sheet and out.reserve(sheet),
                    columns=columns,
                    sheet_bits=bits if os.path.splitext(output)[1].lower() == ".png" else 8,
                    apng=apng and out.reserve(apng),
                    gif=gif and out.reserve(gif),
                    fps=fps,
                )
            if contact_sheet:
                labels = [label for label, _ in sheet_panels]
                cells = [pv.composite(rgba, background) for _, rgba in sheet_panels]
                strip = background if background is not None else (1.0, 1.0, 1.0)
                imageio.write_shaded(
                    out.reserve(contact_sheet), animation.labelled_sheet(cells, labels, columns, color=strip), bits=8
                )
            if difference:
                imageio.write_shaded(out.reserve(difference), difference_pixels, bits=8)

            folder = os.path.dirname(os.path.abspath(json_path))
            report = {
                "toonbake": __version__,
                "kind": "preview",
                "inputs": {
                    "low": plan.digest(low),
                    "textures": [plan.digest(p) for p in textures],
                    "normal_map": plan.digest(normal_map),
                    "high": plan.digest(high),
                    "ramps": list(choice.files),
                    **setup.map_inputs(plan),
                },
                "image": {
                    "width": width * panels,
                    "height": height,
                    "panels": ["low", "high"] if high else ["low"],
                    "low": primary,
                    "background": list(background) if background is not None else None,
                    "samples": samples,
                },
                "camera": {
                    "projection": projection,
                    "fov": fov if projection == "perspective" else None,
                    "up": up,
                    "margin": margin,
                    "centre": [float(c) + 0.0 for c in sphere[0]],
                    "radius": float(sphere[1]),
                    "bounding_sphere": "bounding-box centre, farthest vertex" + (" (low and high)" if high else ""),
                },
                "shading": {
                    "ramp": choice.shade.name,
                    "ndl": setup.ndl or choice.shade.ndl,
                    "filter": setup.filter,
                    "edges": None if choice.edge is None else choice.edge.name,
                    "edge_width": setup.edge_width,
                    "silhouette": silhouette,
                    "light_space": light_space,
                    "toon": setup.toon_record(None, None),
                    "mode": shading_mode,
                    "edge_step": setup.edge_step,
                    "live": (
                        (
                            "eqs. 1-5 per screen sample, bilinear taps of the normal map"
                            if fragment
                            else "the normal map shaded in memory as `toonbake shade`, then looked up"
                        )
                        if normal_map
                        else None
                    ),
                },
                "lines": {
                    "outline": lines.outline,
                    "creases": lines.creases,
                    "crease_angle": crease_angle if lines.creases else None,
                    "width": lines.width,
                    "color": list(lines.color),
                },
                "frames": records,
                "turntable": {"count": frames, "azimuth": views[0].azimuth, "elevation": views[0].elevation}
                if turntable
                else None,
                "previews": {
                    "sheet": sweeping.relative_path(sheet, folder),
                    "apng": sweeping.relative_path(apng, folder),
                    "gif": sweeping.relative_path(gif, folder),
                    "contact_sheet": sweeping.relative_path(contact_sheet, folder),
                    "contact_sheet_panels": [label for label, _ in sheet_panels] if sheet_panels else None,
                    "difference": sweeping.relative_path(difference, folder),
                },
            }
            if high:
                summary = pv.merge_summaries(comparisons)
                summary.update(
                    {
                        "low_normals": "normal map" if normal_map else "low mesh normals (no normal map)",
                        "high_normals": high_scene.normals_source,
                        "metric": "angle between the low and high renders' normals per pixel, over pixels both cover fully",
                    }
                )
                report["compare"] = summary
            write_json(out.reserve(json_path), report)
            plan.write_depfile(out, choice.files)
    finally:
        progress.close()
    if not quiet:
        what = f"{frames} frames {output}" if turntable else output
        click.echo(f"toonbake: wrote {what} ({width * panels} x {height}, low: {primary})", err=True)
        if high:
            s = report["compare"]
            if s["pixels"]:
                click.echo(
                    f"toonbake: normals differ from {high} by {s['mean_deg']:.3f} deg on average "
                    f"(median {s['median_deg']:.3f}, 95% {s['p95_deg']:.3f}) over {s['pixels']} pixels ({s['low_normals']})",
                    err=True,
                )
            else:
                click.echo(f"toonbake: no pixel shows both {low} and {high}; no similarity figure", err=True)
