"""``toonbake export LOW --texture TOON.png -o asset.glb``: a glTF 2.0
binary any viewer or engine opens, the toon atlas as unlit base colour
(or with ``--material mtoon`` a VRM 1.0 MToon material from a ramp)."""

from __future__ import annotations

import os

import click

from toonbake_cli.options import COLOR, command, common_options, depfile_option, print_outputs_option, up_option

#: The --normal-map value that asks for glTF's tangent-space normalTexture.
TANGENT = "tangent"


def default_tangents(low: str) -> str:
    """The tangents file the bake writes beside LOW (``rock.low.obj`` ->
    ``rock.low.tangents.txt``)."""
    return os.path.splitext(low)[0] + ".tangents.txt"


def _tangent_normals(mesh, low, normals, tangents):
    """``(mesh, map PNG bytes, tangents (V, 4), kind, files read)`` for
    --normal-map tangent: a baked tangent map as it is with the bake's
    tangents, or an object-space map converted on the mesh."""
    from toonbake import gltf
    from toonbake.errors import ImageError, OptionError
    from toonbake.imageio import read_image
    from toonbake.tangent import read_tangents

    image = gltf.read_embeddable(normals, option="--normals", min_channels=3)
    header = read_image(normals)
    kind = header.attributes.get("toonbake:map", "normals")
    if kind == "tangent":
        green = header.attributes.get("toonbake:tangent_green", "up")
        if green != "up":
            raise ImageError(
                f"--normals {normals}: a green-{green} tangent map; glTF's normalTexture is green up (bake --green up)"
            )
        path = tangents or default_tangents(low)
        if not os.path.isfile(path):
            raise OptionError(
                "tangents", f"{path}: no such file (the bake writes NAME.low.tangents.txt with --maps tangent)"
            )
        values = gltf.check_tangents(read_tangents(path), len(mesh.vertices), source=path)
        return mesh, image.data, values, "as baked", [normals, path]
    if tangents:
        raise OptionError("tangents", f"{normals} is an object-space map: its tangents are computed on LOW, not read")
    if kind != "normals":
        raise ImageError(f"--normals {normals}: a {kind} map, not a normal map")
    split, values, pixels = gltf.object_to_tangent_map(mesh, header.pixels)
    return split, gltf.png_bytes(pixels), values, "converted from object space", [normals]


def default_name(low: str) -> str:
    """LOW's file stem without a trailing ``.low`` (``rock.low.obj`` -> ``rock``)."""
    stem = os.path.splitext(os.path.basename(low))[0]
    return stem[: -len(".low")] if stem.endswith(".low") and len(stem) > 4 else stem


@command("export")
@click.argument("low", type=click.Path(dir_okay=False))
@click.option(
    "--texture",
    required=True,
    metavar="TOON.png",
    help="The toon atlas (PNG or JPEG, e.g. from `toonbake shade`), embedded byte for byte as the unlit base colour.",
)
@click.option("-o", "--output", required=True, metavar="OUT.glb", help="The glTF 2.0 binary to write.")
@click.option(
    "--normal-map",
    metavar="MAP.png|tangent",
    default=None,
    help="MAP.png: also embed this object-space normal map, named in material.extras.toonbake.objectSpaceNormalTexture (never as glTF's tangent-space normalTexture). `tangent`: write --normals as glTF's normalTexture in the low mesh's MikkTSpace basis, with its TANGENT attribute.",
)
@click.option(
    "--normals",
    metavar="MAP.png",
    default=None,
    help="With --normal-map tangent: the bake's object-space NAME.normals.png (converted to tangent space on LOW) or its NAME.tangent.png (embedded as it is; the kind is read from the file's toonbake:map header).",
)
@click.option(
    "--tangents",
    metavar="FILE.txt",
    default=None,
    help="With a baked tangent map: the tangents the bake wrote [default: LOW's NAME.low.tangents.txt beside it].",
)
@click.option(
    "--material",
    type=click.Choice(["unlit", "pbr", "mtoon"]),
    default="unlit",
    show_default=True,
    help="unlit: the atlas is the colour (KHR_materials_unlit). pbr: the atlas as base colour lit by the engine (metallic 0, roughness 1), where a normal texture shows. mtoon: VRM 1.0 MToon (VRMC_materials_mtoon) from --ramp; --texture is then the base colour texture (an albedo, or white for the ramp's own colours), which MToon shades.",
)
@click.option(
    "--ramp",
    default=None,
    metavar="NAME|FILE",
    help="With --material mtoon: the shade ramp (two-tone, three-tone, cool-warm or an image, as `shade --ramp`) whose lit and dark ends and terminator give baseColorFactor, shadeColorFactor, shadingShiftFactor and shadingToonyFactor [default: two-tone].",
)
@click.option(
    "--base-color",
    type=COLOR,
    default=None,
    help="With --material mtoon: the colour the built-in ramps are tinted with [default: #e8b27d].",
)
@click.option(
    "--shadow-color",
    type=COLOR,
    default=None,
    help="With --material mtoon: multiply the shade colour by this colour (as `shade --shadow-color` on the dark band).",
)
@click.option(
    "--rim",
    type=click.FloatRange(0, 1, min_open=True),
    default=None,
    metavar="W",
    help="With --material mtoon: MToon's parametric rim, the rim colour where N.V <= W (lift W), falling off beyond [default: none].",
)
@click.option("--rim-color", type=COLOR, default=None, help="With --rim: its colour [default: white].")
@click.option(
    "--outline-width",
    type=click.FloatRange(0, min_open=True),
    default=None,
    metavar="W",
    help="With --material mtoon: MToon outlines this wide (mesh units, or with --outline-mode screen the MToon ratio of the screen height) [default: none].",
)
@click.option(
    "--outline-mode",
    type=click.Choice(["world", "screen"]),
    default="world",
    show_default=True,
    help="With --outline-width: outlineWidthMode worldCoordinates or screenCoordinates.",
)
@click.option(
    "--outline-color", type=COLOR, default=None, help="With --outline-width: the outline colour [default: black]."
)
@click.option(
    "--alpha-mode",
    type=click.Choice(["opaque", "mask", "blend"]),
    default="opaque",
    show_default=True,
    help="glTF alphaMode. A toon atlas's alpha is chart coverage, not transparency: keep opaque unless the texture's alpha is meant to cut or blend.",
)
@click.option(
    "--alpha-cutoff",
    type=click.FloatRange(0, 1),
    default=0.5,
    show_default=True,
    help="alphaCutoff with --alpha-mode mask.",
)
@click.option("--double-sided", is_flag=True, help="Mark the material double-sided.")
@up_option(
    "The mesh's up axis, +x, -x, +y, -y, +z or -z (y and z mean +y and +z); any but y adds a node rotation to glTF's y-up, front +z (the mesh data stay in the file's axes)."
)
@click.option("--name", default=None, help="Node, mesh and scene name [default: LOW's stem without .low].")
@click.option(
    "--shader",
    "shader_dir",
    metavar="DIR",
    default=None,
    help="Also write the GLSL ES 3.00 fragment program (toon.glsl, quad.vert, quad.frag) and USAGE.md, a note on using it in a three.js ShaderMaterial, into DIR.",
)
@depfile_option("Write a Make dependency file naming every input of the output.")
@print_outputs_option()
@common_options
def export(
    low,
    texture,
    output,
    normal_map,
    normals,
    tangents,
    material,
    ramp,
    base_color,
    shadow_color,
    rim,
    rim_color,
    outline_width,
    outline_mode,
    outline_color,
    alpha_mode,
    alpha_cutoff,
    double_sided,
    up,
    name,
    shader_dir,
    depfile,
    print_outputs,
    quiet,
):
    """Write LOW (NAME.low.obj, with UVs) textured with a toon atlas as a
    glTF 2.0 binary (.glb).

    Positions, normals, TEXCOORD_0 (v flipped to glTF's convention) and
    indices; the atlas as pbrMetallicRoughness.baseColorTexture with
    KHR_materials_unlit, so the painted bands show as painted (or lit by
    the engine with --material pbr). --material mtoon writes VRM 1.0
    MToon (VRMC_materials_mtoon) instead: lit and shade colours and the
    band's shift and toonyness from --ramp, rim and outlines from --rim and
    --outline-width. --normal-map tangent adds glTF's
    normalTexture in LOW's MikkTSpace basis (green up) and the TANGENT
    attribute (w = bitangent sign: B = cross(N, T) * w). The file is
    byte-identical for the same inputs.
    """
    if os.path.splitext(output)[1].lower() != ".glb":
        raise click.BadParameter(f"{output}: must end in .glb (a glTF 2.0 binary)", param_hint="-o")
    tangent_mode = normal_map == TANGENT
    if tangent_mode and not normals:
        raise click.BadParameter(
            "--normal-map tangent needs --normals MAP.png (the bake's NAME.normals.png or NAME.tangent.png)",
            param_hint="--normals",
        )
    if normals and not tangent_mode:
        raise click.BadParameter("--normals is the map of --normal-map tangent", param_hint="--normals")
    if tangents and not tangent_mode:
        raise click.BadParameter("--tangents goes with --normal-map tangent", param_hint="--tangents")
    mtoon_given = {
        "--ramp": ramp,
        "--base-color": base_color,
        "--shadow-color": shadow_color,
        "--rim": rim,
        "--outline-width": outline_width,
    }
    for option, value in mtoon_given.items():
        if value is not None and material != "mtoon":
            raise click.BadParameter(f"{option} is an MToon parameter: it needs --material mtoon", param_hint=option)
    if rim_color is not None and rim is None:
        raise click.BadParameter("--rim-color goes with --rim W", param_hint="--rim-color")
    if outline_color is not None and outline_width is None:
        raise click.BadParameter("--outline-color goes with --outline-width W", param_hint="--outline-color")
    from toonbake.outputs import OutputPlan

    ramp_file = ramp if ramp is not None and os.path.isfile(ramp) else None
    object_map = normal_map if normal_map and not tangent_mode else None
    plan = OutputPlan(param="output")
    for path in (low, texture, ramp_file, object_map, normals, tangents):
        plan.read(path)
    plan.write(output)
    plan.depfile(depfile)
    if shader_dir:
        from toonbake.live import SOURCES

        # The shader files depend on toonbake only, not on the inputs.
        for n in SOURCES:
            plan.write(os.path.join(shader_dir, n), target=False)
    plan.check()
    if print_outputs:
        click.echo("\n".join(plan.outputs))
        return

    from toonbake import __version__, gltf
    from toonbake.meshio import load_mesh
    from toonbake.outputs import OutputSet
    from toonbake.preview import require_uvs

    mesh = load_mesh(low)
    require_uvs(mesh, low)
    atlas = gltf.read_embeddable(texture, option="--texture")
    object_normals = gltf.read_embeddable(object_map, option="--normal-map", min_channels=3) if object_map else None
    mtoon = None
    if material == "mtoon":
        from toonbake import ramps

        choice = ramps.choose(ramp or "two-tone", base_color=base_color, no_edges=True)
        mtoon = gltf.mtoon_from_ramp(
            choice.shade,
            shadow_color=shadow_color,
            rim=rim,
            rim_color=rim_color or (1.0, 1.0, 1.0),
            outline_mode=None if outline_width is None else f"{outline_mode}Coordinates",
            outline_width=outline_width,
            outline_color=outline_color or (0.0, 0.0, 0.0),
        )
    normal_texture = vertex_tangents = None
    kind = ""
    if tangent_mode:
        mesh, normal_texture, vertex_tangents, kind, used = _tangent_normals(mesh, low, normals, tangents)
        for path in used:
            plan.read(path)
    data = gltf.glb_bytes(
        mesh,
        atlas.data,
        normal_map=object_normals.data if object_normals else None,
        normal_texture=normal_texture,
        tangents=vertex_tangents,
        material=material,
        mtoon=mtoon,
        name=name or default_name(low),
        alpha_mode=alpha_mode,
        alpha_cutoff=alpha_cutoff,
        up=up,
        double_sided=double_sided,
        generator=f"toonbake {__version__}",
    )
    with OutputSet() as out:
        with open(out.reserve(output), "wb") as fh:
            fh.write(data)
        if shader_dir:
            from toonbake.live import shader_files

            for n, text in shader_files().items():
                with open(out.reserve(os.path.join(shader_dir, n)), "w", encoding="utf-8") as fh:
                    fh.write(text)
        plan.write_depfile(out)
    if not quiet:
        extra = " and its object-space normal map (extras)" if object_normals else ""
        extra += f", tangent-space normalTexture ({kind}) and TANGENT" if tangent_mode else ""
        click.echo(
            f"toonbake: wrote {output} ({len(mesh.faces)} faces, {len(mesh.vertices)} vertices, "
            f"{atlas.width} x {atlas.height} {material} toon atlas{extra}; {len(data)} bytes)"
            if mtoon is None
            else f"toonbake: wrote {output} ({len(mesh.faces)} faces, {len(mesh.vertices)} vertices, "
            f"{atlas.width} x {atlas.height} base colour texture, MToon from ramp {choice.shade.name} "
            f"(shift {mtoon.shading_shift:.4g}, toony {mtoon.shading_toony:.4g}){extra}; {len(data)} bytes)",
            err=True,
        )
