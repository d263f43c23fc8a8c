"""``toonbake billboard HIGH -o OUT``: object-space normal map with alpha of
HIGH seen from one view, a row of views, or an octahedral impostor atlas."""

from __future__ import annotations

import os
import time

import click

from toonbake_cli.options import (
    VIEW,
    Progress,
    command,
    common_options,
    crease_angle_option,
    depfile_option,
    json_option,
    max_memory_option,
    print_outputs_option,
    samples_option,
    threads_option,
    up_option,
)

IMAGE_TYPES = {".png": "uint16", ".exr": "float"}


class ViewListType(click.ParamType):
    """``front,right,back,left`` (names or ``AZ:EL``) -> a list of views."""

    name = "LIST"

    def convert(self, value, param, ctx):
        from toonbake.billboard import parse_views
        from toonbake.errors import OptionError

        if isinstance(value, list):
            return value
        try:
            return parse_views(value)
        except OptionError as exc:
            self.fail(exc.detail, param, ctx)


def sidecar_path(output: str) -> str:
    """The default JSON sidecar: OUT with its extension replaced by ``.json``."""
    return os.path.splitext(output)[0] + ".json"


def _rounded(x: float) -> float:
    return float(round(float(x), 12)) + 0.0


@command("billboard")
@click.argument("high", type=click.Path(dir_okay=False))
@click.option(
    "-o",
    "--output",
    required=True,
    metavar="OUT",
    help="Output normal map: .png (16-bit RGBA, linear) or .exr (float).",
)
@click.option(
    "--view",
    "view_list",
    type=VIEW,
    multiple=True,
    help="View: front, right, back, left, top, bottom, or AZ,EL in degrees (the sweep's angles). Repeat for a row of views [default: front].",
)
@click.option(
    "--views",
    type=ViewListType(),
    help="A row of views in one sheet, left to right: names or AZ:EL, comma-separated (e.g. front,right,back,left).",
)
@click.option(
    "--octahedral",
    type=click.IntRange(min=3, max=64),
    metavar="N",
    help="An N x N full-octahedral impostor atlas (cell directions in the JSON).",
)
@up_option("The mesh's up axis, +x, -x, +y, -y, +z or -z (y and z mean +y and +z; as for sweep).")
@click.option(
    "--size",
    type=click.IntRange(min=1),
    default=512,
    show_default=True,
    help="Width and height of each view, in pixels.",
)
@click.option(
    "--margin",
    type=click.FloatRange(0, 1),
    default=0.02,
    show_default=True,
    help="Space around the bounding sphere each side, as a fraction of its diameter.",
)
@samples_option("Rays per pixel (anti-aliased silhouette: fractional alpha).")
@click.option(
    "--back-faces",
    type=click.Choice(["flip", "keep"]),
    default="flip",
    show_default=True,
    help="Where a ray meets the inside of an open mesh: store the normal of the side seen, or the mesh's.",
)
@crease_angle_option("Where HIGH has no normals they are computed, not smoothed across edges sharper than this.")
@json_option("The JSON sidecar (cameras, cells) [default: OUT with .json].")
@threads_option
@max_memory_option("a render")
@depfile_option("Write a Make dependency file naming the input of the outputs.")
@print_outputs_option()
@common_options
def billboard(
    high,
    output,
    view_list,
    views,
    octahedral,
    up,
    size,
    margin,
    samples,
    back_faces,
    crease_angle,
    json_path,
    threads,
    max_memory,
    depfile,
    print_outputs,
    quiet,
):
    """Render an object-space normal map with alpha of HIGH seen from a view.

    Orthographic, framing HIGH's bounding sphere; RGB = (N+1)/2 in HIGH's own
    axes, A = coverage, background 0.5 grey with alpha 0. The image is tagged
    toonbake:kind = billboard, so `toonbake shade` outlines the silhouette.
    Views are in the --up axis's frame (right R, up U, front F; R = +x
    for every axis but +-x). Top and bottom views keep image right = R;
    image up is then -F (top) and F (bottom): -z (top) and +z (bottom) for
    --up y, +y (top) and -y (bottom) for --up z. Also writes a JSON sidecar with the camera of every cell.
    """
    ext = os.path.splitext(output)[1].lower()
    if ext not in IMAGE_TYPES:
        raise click.BadParameter(
            f"{output}: unknown image extension {ext or '(none)'!r}; use .png or .exr", param_hint="-o"
        )
    given = [name for name, value in (("--view", view_list), ("--views", views), ("--octahedral", octahedral)) if value]
    if len(given) > 1:
        raise click.BadParameter("give one of --view, --views and --octahedral", param_hint="/".join(given))
    json_path = json_path or sidecar_path(output)
    from toonbake.outputs import OutputPlan, OutputSet, write_json

    plan = OutputPlan(param="output")
    plan.read(high, "the input HIGH")
    plan.write(output)
    plan.write(json_path)
    plan.depfile(depfile)
    plan.check()
    if print_outputs:
        click.echo("\n".join(plan.outputs))
        return

    from toonbake import __version__, billboard as bb
    from toonbake.imageio import write_image
    from toonbake.meshio import load_mesh

    cells = None
    if octahedral:
        cells = bb.octahedral_views(octahedral, up)
        view_objects, columns, layout = [c.view for c in cells], octahedral, "octahedral"
    elif views or len(view_list) > 1:
        view_objects = list(views or view_list)
        columns, layout = len(view_objects), "views"
    else:
        view_objects, columns, layout = [view_list[0] if view_list else bb.parse_view("front")], 1, "single"
    rows = -(-len(view_objects) // columns)
    # Fail on a huge --size before spending time on loading the mesh.
    bb.check_budget(columns * size, rows * size, samples, faces=0, vertices=0, max_memory=max_memory)

    progress = Progress(quiet)
    t_total = time.perf_counter()
    try:
        progress(f"loading {high}")
        mesh = load_mesh(high)
        sheet = bb.render_sheet(
            mesh,
            view_objects,
            size=size,
            columns=columns,
            up=up,
            margin=margin,
            samples=samples,
            back_faces=back_faces,
            crease_angle=crease_angle,
            threads=threads,
            max_memory=max_memory,
            progress=progress,
        )
    finally:
        progress.close()

    height, width = sheet.pixels.shape[:2]
    labels = ";".join(c.view.label for c in sheet.cameras)
    attrs = {
        "toonbake:kind": "billboard",
        "toonbake:encoding": "object-space normal, RGB=(N+1)/2, A=coverage, background RGB=0.5 A=0",
        "toonbake:layout": layout,
        "toonbake:up": up,
        "toonbake:cell_size": size,
        "toonbake:views": labels,
        "Software": f"toonbake {__version__}",
    }
    cell_records = []
    for k, camera in enumerate(sheet.cameras):
        row, column = divmod(k, columns)
        record = {"index": k, "column": column, "row": row, "x": column * size, "y": row * size}
        record.update(camera.as_dict())
        record["azimuth"], record["elevation"] = _rounded(camera.view.azimuth), _rounded(camera.view.elevation)
        if cells is not None:
            record["octahedral"] = [cells[k].p, cells[k].q]
        cell_records.append(record)
    report = {
        "toonbake": __version__,
        "kind": "billboard",
        "input": plan.digest(high),
        "image": {
            "file": os.path.basename(output),
            "width": width,
            "height": height,
            "encoding": "RGB = (N + 1) / 2 in the mesh file's axes, A = coverage",
            "background": list(bb.BACKGROUND),
            "rows": "row 0 is the top",
        },
        "layout": {"kind": layout, "columns": columns, "rows": rows, "cell_size": size},
        "camera": {
            "projection": "orthographic",
            "up": up,
            "centre": sheet.stats["bounding_sphere"]["centre"],
            "radius": sheet.stats["bounding_sphere"]["radius"],
            "bounding_sphere": sheet.stats["bounding_sphere"]["method"],
            "margin": margin,
            "half_extent": sheet.stats["half_extent"],
            "pixel_size": 2.0 * sheet.stats["half_extent"] / size,
        },
        "options": {"samples": samples, "back_faces": back_faces, "crease_angle": crease_angle},
        "cells": cell_records,
        "faces": sheet.stats["faces"],
        "normals": sheet.stats["normals"],
        "rays": sheet.stats["rays"],
        "pixels": sheet.stats["pixels"],
    }
    if octahedral:
        report["layout"]["octahedral"] = (
            "full sphere; cell (column c, row r) is the view through octahedral coordinates "
            "p = 2c/(N-1) - 1, q = 1 - 2r/(N-1); direction = normalize(x R + y Q + z U) with "
            "(x, y, z) = (p, q, 1 - |p| - |q|), folded ((1 - |q|) sign p, (1 - |p|) sign q) where z < 0; "
            "R = L(90,0), Q = -L(0,0), U = the up axis"
        )
    with OutputSet() as out:
        write_image(out.reserve(output), sheet.pixels, dtype=IMAGE_TYPES[ext], colorspace="linear", attributes=attrs)
        write_json(out.reserve(json_path), report)
        plan.write_depfile(out)
    if not quiet:
        covered = sheet.stats["pixels"]["covered"] / max(1, sheet.stats["pixels"]["total"])
        click.echo(
            f"toonbake: rendered {output} ({width}x{height}, {len(sheet.cameras)} view{'s' if len(sheet.cameras) > 1 else ''}, "
            f"{100 * covered:.1f}% covered) in {time.perf_counter() - t_total:.1f} s",
            err=True,
        )
