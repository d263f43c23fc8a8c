"""``toonbake shade``: the paper's cartoon shading of a normal map.

Also home of the shading options that ``toonbake sweep`` shares
(:func:`shading_options`, :class:`Shading`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import click

from toonbake_cli.options import COLOR, EDGE_STEP, LIGHT, VECTOR, Progress, common_options, line_mask_option, toon_options

#: cli.md's example light: from the upper right, in front.
DEFAULT_LIGHT = (0.3, 0.6, 1.0)


def shading_options(f):
    """The options of eqs. 1-5, shared by ``shade`` and ``sweep``."""
    options = [
        click.option(
            "--ramp",
            default="two-tone",
            show_default=True,
            metavar="NAME|FILE",
            help="Shade ramp: two-tone, three-tone, cool-warm, or an image n x 1 (shade) "
            "or n x 2 (row 0 shade, row 1 edge weights), used as stored (display values).",
        ),
        click.option(
            "--base-color", type=COLOR, default=None, help="Colour the built-in ramps are tinted with [default: #e8b27d]."
        ),
        click.option(
            "--ndl",
            type=click.Choice(["clamp", "half"]),
            default=None,
            help="Ramp coordinate: clamp(N.L, 0, 1) or (1 + N.L)/2 [default: the ramp's; half for cool-warm, else clamp].",
        ),
        click.option(
            "--filter",
            "filter_",
            type=click.Choice(["nearest", "linear"]),
            default="nearest",
            show_default=True,
            help="Ramp sampling (nearest texel, or GPU-style linear).",
        ),
        click.option("--edge-ramp", metavar="FILE", default=None, help="Edge weight ramp image, n x 1, sampled at 1 - M."),
        click.option(
            "--edge-threshold",
            type=float,
            default=None,
            metavar="T",
            help="Built-in edge ramp: outline where M > T (M of eq. 2) [default: 0.03].",
        ),
        click.option(
            "--edge-width",
            type=click.FloatRange(min=0),
            default=0.0,
            show_default=True,
            metavar="K",
            help="Grow the outlines by K edge steps (K x S texels, anti-aliased); 0 is the 3x3 stencil.",
        ),
        click.option(
            "--edge-step",
            type=EDGE_STEP,
            default="auto",
            show_default=True,
            metavar="auto|S",
            help="Eq. 1's neighbours sit S texels away (bilinear when fractional); auto = max(1, N/1024) for an N-texel map, "
            "so every map size gets the same lines. 1 is the paper's equation literally.",
        ),
        click.option(
            "--despeckle",
            is_flag=True,
            help="Remove isolated outline texels (no other outline texel among the 8 neighbours at the edge step). "
            "Off: the equations' lines as they are.",
        ),
        click.option(
            "--merge-lines",
            is_flag=True,
            help="Merge lines at most two steps apart (the two walls of a thin groove, a dashed line's gaps) "
            "into one [default: off].",
        ),
        click.option("--edge-color", type=COLOR, default=None, help="Outline colour [default: black, C' = C x W]."),
        click.option("--no-edges", is_flag=True, help="No outlines (W = 1)."),
        click.option(
            "--silhouette/--no-silhouette",
            default=None,
            help="Outline where alpha is 0 (a billboard) or not (an atlas: chart borders draw no line) "
            "[default: the map's toonbake:kind, else a billboard if its alpha-0 texels share one colour].",
        ),
        click.option(
            "--bits",
            type=click.Choice(["8", "16", "32"]),
            default=None,
            help="Output bits per channel: PNG 8 or 16, EXR 16 (half) or 32 [default: PNG 8, EXR 16].",
        ),
        click.option("--jobs", type=click.IntRange(min=1), default=None, help="Threads [default: one per core]."),
        click.option("--depfile", metavar="FILE", default=None, help="Also write a Make depfile of what was read."),
        click.option("--print-outputs", is_flag=True, help="Print the files that would be written, and stop."),
    ]
    for option in reversed(options):
        f = option(f)
    return common_options(toon_options(f))


def lights_option(help: str, *, default_text: str | None = None):
    """A repeatable ``--light X,Y,Z[,I]`` (intensity I > 0, default 1)."""
    return click.option(
        "--light",
        "lights",
        type=LIGHT,
        multiple=True,
        metavar="X,Y,Z[,I]",
        help=help + (f" [default: {default_text}]" if default_text else ""),
    )


def default_light(up: str = "y") -> tuple:
    """:data:`DEFAULT_LIGHT` (right, up, front in y-up terms) in the world
    axes of the up axis ``up``: itself for y, (0.3, -1, 0.6) for z."""
    from toonbake.conventions import from_up_frame

    return from_up_frame(DEFAULT_LIGHT, up)


def given_lights(lights: tuple, default=DEFAULT_LIGHT) -> list[tuple]:
    """The ``--light`` values, or ``[default]`` when none is given (None: no default)."""
    if lights:
        return list(lights)
    return [] if default is None else [tuple(default)]


@dataclass(frozen=True)
class Shading:
    """Parsed shading options; :meth:`load` reads the ramps and the map."""

    ramp: str
    base_color: tuple | None
    ndl: str | None
    filter: str
    edge_ramp: str | None
    edge_threshold: float | None
    edge_width: float
    edge_step: str | float
    despeckle: bool
    merge_lines: bool
    edge_color: tuple | None
    no_edges: bool
    silhouette: bool | None
    jobs: int | None
    shadow_color: tuple | None = None
    specular: float | None = None
    specular_color: tuple | None = None
    rim: float | None = None
    rim_color: tuple | None = None
    albedo: str | None = None
    occlusion: str | None = None

    @classmethod
    def from_options(cls, options: dict) -> "Shading":
        if options["no_edges"]:
            for name in ("edge_width", "edge_color", "despeckle", "merge_lines"):
                if options[name]:
                    raise click.BadParameter("contradicts --no-edges", param_hint=f"--{name.replace('_', '-')}")
        for colour, band in (("specular_color", "specular"), ("rim_color", "rim")):
            if options[colour] is not None and options[band] is None:
                raise click.BadParameter(f"applies to --{band}, which is not given", param_hint=f"--{colour.replace('_', '-')}")
        return cls(
            shadow_color=options["shadow_color"],
            specular=options["specular"],
            specular_color=options["specular_color"],
            rim=options["rim"],
            rim_color=options["rim_color"],
            albedo=options["albedo_path"],
            occlusion=options["occlusion_path"],
            ramp=options["ramp"],
            base_color=options["base_color"],
            ndl=options["ndl"],
            filter=options["filter_"],
            edge_ramp=options["edge_ramp"],
            edge_threshold=options["edge_threshold"],
            edge_width=options["edge_width"],
            edge_step=options["edge_step"],
            despeckle=options["despeckle"],
            merge_lines=options["merge_lines"],
            edge_color=options["edge_color"],
            no_edges=options["no_edges"],
            silhouette=options["silhouette"],
            jobs=options["jobs"],
        )

    def choose_ramps(self, progress):
        """Resolve (and read) the shade and edge ramps: a RampChoice."""
        from toonbake import ramps

        progress("reading ramps")
        return ramps.choose(
            self.ramp,
            base_color=self.base_color,
            edge_ramp=self.edge_ramp,
            edge_threshold=self.edge_threshold,
            no_edges=self.no_edges,
        )

    def read(self, normals_path: str, progress):
        """Read the ramps and the normal map; returns (ramps, pixels,
        silhouette, seam_rings), the last two from the map's header unless
        given."""
        from toonbake import imageio, shade

        choice = self.choose_ramps(progress)
        progress(f"reading {normals_path}")
        pixels, attributes = imageio.read_normal_map(normals_path)
        silhouette = self.silhouette if self.silhouette is not None else shade.detect_silhouette(pixels, attributes)
        return choice, pixels, silhouette, shade.header_seam_rings(attributes, source=normals_path)


    def prepare(self, pixels, choice, silhouette: bool, *, seam_rings: int = 0, **lines):
        """:func:`toonbake.shade.prepare` with these options; ``lines``:
        its ``curvature``, ``curvature_threshold`` and ``line_mask``."""
        from toonbake import shade

        return shade.prepare(
            pixels,
            edge_ramp=choice.edge,
            filter=self.filter,
            silhouette=silhouette,
            edge_width=self.edge_width,
            edge_step=self.edge_step,
            edge_color=self.edge_color or (0.0, 0.0, 0.0),
            seam_rings=seam_rings,
            despeckle=self.despeckle,
            merge_lines=self.merge_lines,
            jobs=self.jobs,
            **lines,
        )

    @property
    def maps(self) -> dict:
        """{option: path or None} of the toon controls' input maps."""
        return {"--albedo": self.albedo, "--occlusion": self.occlusion}

    @property
    def map_files(self) -> list[str]:
        """The toon controls' input files given (for depfiles)."""
        return [p for p in (self.albedo, self.occlusion) if p]

    def read_toon_maps(self, shape: tuple[int, int], progress) -> dict:
        """Read --albedo and --occlusion for a normal map of ``shape`` (H, W):
        {shade_prepared's parameter: array}; InputError naming the file."""
        from toonbake import imageio

        maps = {}
        if self.albedo is not None:
            progress(f"reading {self.albedo}")
            maps["albedo"] = imageio.read_albedo(self.albedo, shape)
        if self.occlusion is not None:
            progress(f"reading {self.occlusion}")
            maps["occlusion"] = imageio.read_occlusion(self.occlusion, shape)
        return maps

    def style(self, choice, seam_rings: int, **more):
        """The :class:`toonbake.preview.Style` of these options (preview and
        view shade the mesh with it); ``more`` adds or overrides fields."""
        from toonbake.preview import Style

        fields = dict(
            filter=self.filter,
            ndl=self.ndl,
            edge_width=self.edge_width,
            edge_color=self.edge_color or (0.0, 0.0, 0.0),
            edge_step=self.edge_step,
            seam_rings=seam_rings,
            despeckle=self.despeckle,
            merge_lines=self.merge_lines,
            jobs=self.jobs,
        )
        fields.update(more)
        return Style(choice.shade, choice.edge, **fields)

    def toon(self, maps: dict | None = None, view=None) -> dict:
        """The keyword arguments of :func:`toonbake.shade.shade_prepared`
        for the toon controls (``maps`` from :meth:`read_toon_maps`)."""
        from toonbake.shade import WHITE

        out = dict(
            shadow_color=self.shadow_color,
            specular=self.specular,
            specular_color=self.specular_color or WHITE,
            rim=self.rim,
            rim_color=self.rim_color or WHITE,
            **(maps or {}),
        )
        if view is not None:
            out["view"] = tuple(view)
        return out

    def toon_record(self, lights, view) -> dict:
        """The toon controls for a JSON sidecar: the lights (direction,
        intensity; omitted when ``lights`` is None), the view vector (None:
        per fragment) and the bands; the maps are :meth:`map_inputs`."""
        from toonbake.shade import WHITE, light_list

        record = {}
        if lights is not None:
            directions, intensities = light_list(lights) if len(lights) else ([], [])
            record["lights"] = [{"direction": [float(c) for c in d], "intensity": float(i)} for d, i in zip(directions, intensities)]
        record.update(
            view_vector=None if view is None else [float(c) for c in view],
            shadow_color=None if self.shadow_color is None else list(self.shadow_color),
            specular=self.specular,
            specular_color=list(self.specular_color or WHITE) if self.specular is not None else None,
            rim=self.rim,
            rim_color=list(self.rim_color or WHITE) if self.rim is not None else None,
        )
        return record

    def map_inputs(self, sha256) -> dict:
        """{"albedo": {path, sha256} or None, "occlusion": ...} for a sidecar's inputs."""
        return {
            name: None if path is None else {"path": path, "sha256": sha256(path)}
            for name, path in (("albedo", self.albedo), ("occlusion", self.occlusion))
        }

    def describe(self, choice, silhouette: bool, shape: tuple[int, int], seam_rings: int = 0) -> str:
        from toonbake import shade

        edges = "no edges" if choice.edge is None else f"edges {choice.edge.name}"
        step = shade.resolve_edge_step(self.edge_step, shape)
        rings = f", {seam_rings} seam rings" if seam_rings and not silhouette else ""
        return f"ramp {choice.shade.name}, {edges}, edge step {step:g}, silhouette {'on' if silhouette else 'off'}{rings}"


def check_outputs(normals: str, outputs: list[str], inputs: dict | None = None) -> None:
    """Refuse an output named twice or naming an input (it would be lost):
    NORMALS or one of ``inputs`` {option: path or None}."""
    named = {os.path.abspath(normals): "the input NORMALS"}
    named.update({os.path.abspath(path): f"the {option} map" for option, path in (inputs or {}).items() if path})
    seen = set()
    for path in outputs:
        where = os.path.abspath(path)
        if where in named or where in seen:
            raise click.BadParameter(f"{path} is {named.get(where, 'named twice as an output')}", param_hint="-o")
        seen.add(where)


def read_line_maps(shape: tuple[int, int], progress, *, curvature=None, line_mask=None) -> dict:
    """Read the extra line maps given (paths or None) for a normal map of
    ``shape`` (H, W): {prepare's parameter: (H, W) float32}; InputError
    naming the file unless it has that size."""
    from toonbake import imageio

    maps = {}
    for name, path, what in (("curvature", curvature, "curvature map"), ("line_mask", line_mask, "line mask")):
        if path is not None:
            progress(f"reading {path}")
            maps[name] = imageio.read_plane(path, shape, what=what)
    return maps


def write_depfile(out, path: str | None, targets: list[str], prerequisites: list[str]) -> None:
    """Write a Make depfile through the OutputSet ``out`` (if asked for)."""
    if path is None:
        return
    from toonbake.outputs import depfile_text

    with open(out.reserve(path), "w", encoding="utf-8") as fh:
        fh.write(depfile_text(targets, prerequisites))


@click.command("shade")
@click.argument("normals", metavar="NORMALS")
@click.option("-o", "--output", "output", required=True, metavar="OUT", help="Output image: .png (sRGB) or .exr (linear).")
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
    from toonbake.outputs import OutputSet

    ctx = click.get_current_context()
    if curvature_path is None and ctx.get_parameter_source("curvature_threshold") is not click.core.ParameterSource.DEFAULT:
        raise click.BadParameter("applies to --curvature, which is not given", param_hint="--curvature-threshold")
    setup = Shading.from_options(options)
    bits = imageio.shaded_bits(output, None if bits is None else int(bits))
    written = [output] + ([depfile] if depfile else [])
    extra_maps = {"--curvature": curvature_path, "--line-mask": line_mask_path, **setup.maps}
    light = given_lights(lights)
    check_outputs(normals, written, extra_maps)
    if print_outputs:
        click.echo("\n".join(written))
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
        rgba = shading.shade_prepared(prepared, light, ramp=choice.shade, filter=setup.filter, ndl=setup.ndl, jobs=setup.jobs, **toon)
        progress(f"writing {output}")
        with OutputSet() as out:
            imageio.write_shaded(out.reserve(output), rgba, bits=bits)
            write_depfile(out, depfile, [output], [normals, *choice.files, *[p for p in extra_maps.values() if p]])
    finally:
        progress.close()
    if not quiet:
        height, width = rgba.shape[:2]
        click.echo(f"toonbake: wrote {output} ({width} x {height}; {setup.describe(choice, silhouette, (height, width), rings)})", err=True)
