"""The parsed shading options of ``shade``, ``sweep``, ``preview`` and
``view`` (declared once in :func:`toonbake_cli.options.shading_options`),
and the reads they imply (ramps, the normal map, the toon and line maps).
A helper of the command modules, not a command.
"""

from __future__ import annotations

from dataclasses import dataclass

import click

from toonbake_cli.options import flag_for


@dataclass(frozen=True)
class Shading:
    """Parsed shading options; :meth:`read` reads the ramps and the map."""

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
    def from_options(cls, options: dict) -> Shading:
        command = click.get_current_context().command
        if options["no_edges"]:
            for name in ("edge_width", "edge_color", "despeckle", "merge_lines"):
                if options[name]:
                    raise click.BadParameter("contradicts --no-edges", param_hint=flag_for(command, name))
        for colour, band in (("specular_color", "specular"), ("rim_color", "rim")):
            if options[colour] is not None and options[band] is None:
                raise click.BadParameter(
                    f"applies to {flag_for(command, band)}, which is not given", param_hint=flag_for(command, colour)
                )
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
            record["lights"] = [
                {"direction": [float(c) for c in d], "intensity": float(i)} for d, i in zip(directions, intensities)
            ]
        record.update(
            view_vector=None if view is None else [float(c) for c in view],
            shadow_color=None if self.shadow_color is None else list(self.shadow_color),
            specular=self.specular,
            specular_color=list(self.specular_color or WHITE) if self.specular is not None else None,
            rim=self.rim,
            rim_color=list(self.rim_color or WHITE) if self.rim is not None else None,
        )
        return record

    def map_inputs(self, plan) -> dict:
        """{"albedo": {path, sha256} or None, "occlusion": ...} for a sidecar's
        inputs (digests from the :class:`toonbake.outputs.OutputPlan` ``plan``)."""
        return {name: plan.digest(path) for name, path in (("albedo", self.albedo), ("occlusion", self.occlusion))}

    def describe(self, choice, silhouette: bool, shape: tuple[int, int], seam_rings: int = 0) -> str:
        from toonbake import shade

        edges = "no edges" if choice.edge is None else f"edges {choice.edge.name}"
        step = shade.resolve_edge_step(self.edge_step, shape)
        rings = f", {seam_rings} seam rings" if seam_rings and not silhouette else ""
        return (
            f"ramp {choice.shade.name}, {edges}, edge step {step:g}, silhouette {'on' if silhouette else 'off'}{rings}"
        )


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
