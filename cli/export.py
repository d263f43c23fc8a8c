"""``toonbake export LOW --texture TOON.png -o asset.glb``: a glTF 2.0
binary any viewer or engine opens, the toon atlas as unlit base colour."""

from __future__ import annotations

import os

import click

from toonbake_cli.options import common_options


def default_name(low: str) -> str:
    """LOW's file stem without a trailing ``.low`` (``rock.low.obj`` -> ``rock``)."""
    stem = os.path.splitext(os.path.basename(low))[0]
    return stem[: -len(".low")] if stem.endswith(".low") and len(stem) > 4 else stem


@click.command("export", context_settings={"help_option_names": ["-h", "--help"]})
@click.argument("low", type=click.Path(dir_okay=False))
@click.option("--texture", required=True, metavar="TOON.png", help="The toon atlas (PNG or JPEG, e.g. from `toonbake shade`), embedded byte for byte as the unlit base colour.")
@click.option("-o", "--output", required=True, metavar="OUT.glb", help="The glTF 2.0 binary to write.")
@click.option("--normal-map", metavar="MAP.png", default=None, help="Also embed the object-space normal map (PNG), named in material.extras.toonbake.objectSpaceNormalTexture; never as glTF's tangent-space normalTexture.")
@click.option("--alpha-mode", type=click.Choice(["opaque", "mask", "blend"]), default="opaque", show_default=True, help="glTF alphaMode. A toon atlas's alpha is chart coverage, not transparency: keep opaque unless the texture's alpha is meant to cut or blend.")
@click.option("--alpha-cutoff", type=click.FloatRange(0, 1), default=0.5, show_default=True, help="alphaCutoff with --alpha-mode mask.")
@click.option("--double-sided", is_flag=True, help="Mark the material double-sided.")
@click.option("--up", type=click.Choice(["y", "z"]), default="y", show_default=True, help="The mesh's up axis; z adds a node rotation to glTF's y-up (the mesh data stay in the file's axes).")
@click.option("--name", default=None, help="Node, mesh and scene name [default: LOW's stem without .low].")
@click.option("--shader", "shader_dir", metavar="DIR", default=None, help="Also write the GLSL ES 3.00 fragment program (toon.glsl, quad.vert, quad.frag) and USAGE.md, a note on using it in a three.js ShaderMaterial, into DIR.")
@click.option("--depfile", type=click.Path(dir_okay=False), help="Write a Make dependency file naming every input of the output.")
@click.option("--print-outputs", is_flag=True, help="Print the files this command would write, one per line, and exit.")
@common_options
def export(low, texture, output, normal_map, alpha_mode, alpha_cutoff, double_sided, up, name, shader_dir, depfile, print_outputs, quiet):
    """Write LOW (NAME.low.obj, with UVs) textured with a toon atlas as a
    glTF 2.0 binary (.glb).

    Positions, normals, TEXCOORD_0 (v flipped to glTF's convention) and
    indices; the atlas as pbrMetallicRoughness.baseColorTexture with
    KHR_materials_unlit, so the painted bands show as painted. The file is
    byte-identical for the same inputs.
    """
    if os.path.splitext(output)[1].lower() != ".glb":
        raise click.BadParameter(f"{output}: must end in .glb (a glTF 2.0 binary)", param_hint="-o")
    outputs = [output] + ([depfile] if depfile else [])
    if shader_dir:
        from toonbake.live import SOURCES

        outputs += [os.path.join(shader_dir, n) for n in SOURCES]
    inputs = [low, texture] + ([normal_map] if normal_map else [])
    read = {os.path.abspath(p) for p in inputs}
    if any(os.path.abspath(p) in read for p in outputs):
        raise click.BadParameter("an output names one of the inputs", param_hint="-o/--depfile")
    if len({os.path.abspath(p) for p in outputs}) != len(outputs):
        raise click.BadParameter("two outputs name the same file", param_hint="-o/--depfile")
    if print_outputs:
        click.echo("\n".join(outputs))
        return

    from toonbake import __version__
    from toonbake import gltf
    from toonbake.meshio import load_mesh
    from toonbake.outputs import OutputSet, depfile_text
    from toonbake.preview import require_uvs

    mesh = load_mesh(low)
    require_uvs(mesh, low)
    atlas = gltf.read_embeddable(texture, option="--texture")
    normals = gltf.read_embeddable(normal_map, option="--normal-map", min_channels=3) if normal_map else None
    data = gltf.glb_bytes(
        mesh,
        atlas.data,
        normal_map=normals.data if normals else None,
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
        if depfile:
            with open(out.reserve(depfile), "w", encoding="utf-8") as fh:
                fh.write(depfile_text([output], inputs))
    if not quiet:
        extra = " and its object-space normal map (extras)" if normals else ""
        click.echo(
            f"toonbake: wrote {output} ({len(mesh.faces)} faces, {len(mesh.vertices)} vertices, "
            f"{atlas.width} x {atlas.height} unlit toon atlas{extra}; {len(data)} bytes)",
            err=True,
        )
