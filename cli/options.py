"""The options, value types and command class the commands share, declared once.

Model: rasterio's ``rio/options.py``. A command module imports from here (and
from :mod:`toonbake_cli.shading`), never from another command module; only
:mod:`toonbake_cli.main` imports the commands. Each type calls ``self.fail``
on a bad value, which click reports as a usage error (exit 2, via
:func:`toonbake_cli.main.main`). Option factories take the per-command wording
(e.g. ``what="a render"``) so the help keeps each command's meaning.
"""

from __future__ import annotations

import math
import os
import re
import sys
import threading
import time

import click

CONTEXT_SETTINGS = {"help_option_names": ["-h", "--help"]}


class OptionUsageError(click.ClickException):
    """A library :class:`toonbake.errors.OptionError` as the command-line user
    sees it: ``--flag: detail``, exit status 2 (cli.md: a bad value)."""

    exit_code = 2


def flag_for(command: click.Command, name: str) -> str:
    """The command-line spelling of the Python parameter ``name`` (the one
    place library parameter names become flags): the flag of ``command``'s
    click parameter of that name as written first (``output`` -> ``-o``), an
    argument's metavar (``normals`` -> ``NORMALS``), else ``--name-with-dashes``
    (``filter`` -> ``--filter`` where the click parameter is ``filter_``)."""
    for param in command.params:
        if param.name == name:
            return param.opts[0] if isinstance(param, click.Option) else param.human_readable_name
    return "--" + name.replace("_", "-")


class Command(click.Command):
    """A toonbake command: a library OptionError raised while it runs becomes
    an :class:`OptionUsageError` naming this command's flag (rio's
    ``BadParameter(param_hint=...)`` at the edge)."""

    def invoke(self, ctx: click.Context):
        from toonbake.errors import OptionError

        try:
            return super().invoke(ctx)
        except OptionError as exc:
            raise OptionUsageError(f"{flag_for(ctx.command, exc.param)}: {exc.detail}") from exc


def command(name: str | None = None, **kwargs):
    """``@click.command`` with the toonbake :class:`Command` class and ``-h``."""
    return click.command(name, cls=Command, context_settings=dict(CONTEXT_SETTINGS), **kwargs)


def stack(*options):
    """One decorator applying ``options`` so they list in the given order."""

    def decorate(f):
        for option in reversed(options):
            f = option(f)
        return f

    return decorate


class VectorType(click.ParamType):
    """``X,Y,Z`` -> a unit 3-tuple of floats (cli.md: vectors are normalised)."""

    name = "X,Y,Z"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        parts = str(value).replace(" ", "").split(",")
        try:
            xyz = [float(p) for p in parts]
        except ValueError:
            self.fail(f"{value!r} is not three numbers X,Y,Z", param, ctx)
        if len(xyz) != 3 or not all(math.isfinite(c) for c in xyz):
            self.fail(f"{value!r} is not three finite numbers X,Y,Z", param, ctx)
        length = math.sqrt(sum(c * c for c in xyz))
        if length < 1e-12:
            self.fail(f"{value!r} is a zero vector; it has no direction", param, ctx)
        return tuple(c / length for c in xyz)


class LightType(click.ParamType):
    """``X,Y,Z`` or ``X,Y,Z,I`` -> a unit direction 3-tuple, or that plus the
    intensity I > 0 as a 4-tuple (``toonbake.shade.light_list`` takes both)."""

    name = "X,Y,Z[,I]"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        parts = str(value).replace(" ", "").split(",")
        try:
            numbers = [float(p) for p in parts]
        except ValueError:
            self.fail(f"{value!r} is not three numbers X,Y,Z (or four, X,Y,Z,I)", param, ctx)
        if len(numbers) not in (3, 4) or not all(math.isfinite(c) for c in numbers):
            self.fail(f"{value!r} is not three finite numbers X,Y,Z (or four, X,Y,Z,I)", param, ctx)
        xyz = numbers[:3]
        length = math.sqrt(sum(c * c for c in xyz))
        if length < 1e-12:
            self.fail(f"{value!r} is a zero vector; it has no direction", param, ctx)
        if len(numbers) == 4 and not numbers[3] > 0:
            self.fail(f"{value!r}: the intensity I must be more than 0", param, ctx)
        return tuple(c / length for c in xyz) + tuple(numbers[3:])


class EdgeStepType(click.ParamType):
    """``auto`` or a positive number of texels (the edge stencil's step)."""

    name = "auto|S"

    def convert(self, value, param, ctx):
        if isinstance(value, float) or value == "auto":
            return value
        text = str(value).strip().lower()
        if text == "auto":
            return "auto"
        try:
            step = float(text)
        except ValueError:
            self.fail(f"{value!r} is neither auto nor a number of texels", param, ctx)
        if not (math.isfinite(step) and step > 0):
            self.fail(f"{value!r} is not a positive number of texels", param, ctx)
        return step


class ColorType(click.ParamType):
    """``#rrggbb``, ``rrggbb`` or ``R,G,B`` (0-1 floats) -> an RGB 3-tuple in [0, 1]."""

    name = "COLOR"

    def convert(self, value, param, ctx):
        if isinstance(value, tuple):
            return value
        text = str(value).strip()
        match = re.fullmatch(r"#?([0-9a-fA-F]{6})", text)
        if match:
            h = match.group(1)
            return tuple(int(h[i : i + 2], 16) / 255.0 for i in (0, 2, 4))
        try:
            rgb = tuple(float(p) for p in text.split(","))
        except ValueError:
            rgb = ()
        if len(rgb) != 3 or not all(0.0 <= c <= 1.0 for c in rgb):
            self.fail(f"{value!r} is not a colour (#rrggbb or R,G,B in 0..1)", param, ctx)
        return rgb


class ByteSizeType(click.ParamType):
    """``512M``, ``8G``, ``1.5G`` or a plain byte count -> int bytes."""

    name = "SIZE"
    _UNITS = {"": 1, "K": 1 << 10, "M": 1 << 20, "G": 1 << 30, "T": 1 << 40}

    def convert(self, value, param, ctx):
        if isinstance(value, int):
            return value
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+)\s*([KMGT]?)i?B?\s*", str(value), re.IGNORECASE)
        if not match or float(match.group(1)) <= 0:
            self.fail(f"{value!r} is not a memory size like 512M or 8G", param, ctx)
        return int(float(match.group(1)) * self._UNITS[match.group(2).upper()])


class UpAxisType(click.ParamType):
    """``+x``, ``-x``, ``+y``, ``-y``, ``+z``, ``-z`` (``y`` and ``z`` for +y
    and +z) -> the recorded spelling (:func:`toonbake.conventions.up_axis`:
    ``+y`` -> ``y``, ``+z`` -> ``z``)."""

    name = "+x|-x|+y|-y|+z|-z"

    def convert(self, value, param, ctx):
        from toonbake.conventions import up_axis
        from toonbake.errors import OptionError

        try:
            return up_axis(value)
        except OptionError as error:
            self.fail(error.detail, param, ctx)


class ViewType(click.ParamType):
    """A view name or ``AZ,EL`` in degrees -> :class:`toonbake.billboard.View`."""

    name = "NAME|AZ,EL"

    def convert(self, value, param, ctx):
        from toonbake.billboard import View, parse_view
        from toonbake.errors import OptionError

        if isinstance(value, View):
            return value
        try:
            return parse_view(value)
        except OptionError as exc:
            self.fail(exc.detail, param, ctx)


class SizeType(click.ParamType):
    """``WxH`` (or ``N``, a square) -> (width, height) in pixels."""

    name = "WxH"

    def convert(self, value, param, ctx):
        from toonbake.errors import OptionError
        from toonbake.preview import parse_size

        if isinstance(value, tuple):
            return value
        try:
            return parse_size(value)
        except OptionError as exc:
            self.fail(exc.detail, param, ctx)


VECTOR = VectorType()
UP_AXIS = UpAxisType()
LIGHT = LightType()
COLOR = ColorType()
EDGE_STEP = EdgeStepType()
BYTE_SIZE = ByteSizeType()
VIEW = ViewType()
SIZE = SizeType()


def extension_check(*extensions: str):
    """A click callback refusing a path that does not end in one of ``extensions``."""

    def check(ctx, param, path):
        if path is not None and os.path.splitext(path)[1].lower() not in extensions:
            raise click.BadParameter(f"{path}: must end in {' or '.join(extensions)}")
        return path

    return check


# -- options several commands take ------------------------------------------


def quiet_option(f):
    return click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")(f)


def debug_option(f):
    return click.option("--debug", is_flag=True, expose_value=False, help="Show the Python traceback of a failure.")(f)


def common_options(f):
    """--quiet and --debug, on every command."""
    return quiet_option(debug_option(f))


def up_option(help: str):
    """The ``--up`` axis option of billboard, preview, sweep, view and export."""
    return click.option("--up", type=UP_AXIS, default="y", show_default=True, metavar=UP_AXIS.name, help=help)


def max_memory_option(what: str):
    """``--max-memory SIZE``; ``what`` is "a bake" or "a render"."""
    return click.option(
        "--max-memory",
        type=BYTE_SIZE,
        default="8G",
        show_default=True,
        help=f"Refuse {what} estimated to need more memory than this.",
    )


def crease_angle_option(help: str):
    """``--crease-angle DEGREES`` in [0, 180] (default 60); ``help`` says where it applies."""
    return click.option("--crease-angle", type=click.FloatRange(0, 180), default=60.0, show_default=True, help=help)


def samples_option(help: str, *, maximum: int = 256):
    """``--samples N`` per texel or pixel, 1 to ``maximum``."""
    return click.option("--samples", type=click.IntRange(min=1, max=maximum), default=1, show_default=True, help=help)


def threads_option(f):
    """``--threads N`` for the ray casting."""
    return click.option(
        "--threads", type=click.IntRange(min=1, max=256), help="Ray-casting threads [default: the CPUs available]."
    )(f)


def depfile_option(help: str = "Write a Make dependency file naming every input of the outputs."):
    return click.option("--depfile", type=click.Path(dir_okay=False), metavar="FILE", help=help)


def print_outputs_option(help: str = "Print the files this command would write, one per line, and exit."):
    return click.option("--print-outputs", is_flag=True, help=help)


def json_option(help: str):
    """``--json FILE``, the JSON sidecar of billboard, sweep and preview."""
    return click.option("--json", "json_path", type=click.Path(dir_okay=False), metavar="FILE", default=None, help=help)


def animation_options(*, needs: str | None = None, columns_help: str):
    """The frame previews of sweep and preview: ``--sheet``, ``--columns``,
    ``--apng``, ``--gif``, ``--fps``, ``--preview-size``. ``needs`` names the
    option without which they do not apply (preview's ``--turntable``)."""
    lead = f"With {needs}: a" if needs else "Also write a"
    return stack(
        click.option(
            "--sheet",
            metavar="FILE.png",
            default=None,
            callback=extension_check(".png"),
            help=f"With {needs}: all frames in one grid."
            if needs
            else "Also write all frames in one grid (contact sheet).",
        ),
        click.option("--columns", type=click.IntRange(min=1), default=None, help=columns_help),
        click.option(
            "--apng",
            metavar="FILE",
            default=None,
            callback=extension_check(".png", ".apng"),
            help=f"{lead} looping animated PNG.",
        ),
        click.option(
            "--gif", metavar="FILE", default=None, callback=extension_check(".gif"), help=f"{lead} looping GIF."
        ),
        click.option(
            "--fps",
            type=click.FloatRange(min=0, min_open=True),
            default=12.0,
            show_default=True,
            help="Frame rate of --apng and --gif.",
        ),
        click.option(
            "--preview-size",
            type=click.IntRange(min=0),
            default=256,
            show_default=True,
            help="Longest side of a frame in --sheet, --apng and --gif (integer box filter); 0: full size.",
        ),
    )


def camera_options(*, page: bool = False):
    """The orbit camera of preview (an image) and view (``page``: its first
    frame): ``--light-space``, ``--view``, ``--up``, ``--size``,
    ``--projection``, ``--fov``, ``--margin``, ``--background``."""
    first = "Initial camera" if page else "Camera"
    return stack(
        click.option(
            "--light-space",
            type=click.Choice(["object", "view"]),
            default="object",
            show_default=True,
            help=f"--light in object space (as `shade`), or in the {'initial ' if page else ''}camera's frame (x right, y up, z towards the camera"
            + ("" if page else ": it turns with a turntable")
            + ").",
        ),
        click.option(
            "--view",
            type=VIEW,
            default="30,20",
            show_default=True,
            help=f"{first} direction: front, right, back, left, top, bottom, or AZ,EL in degrees (as billboard and sweep).",
        ),
        up_option(
            "The mesh's up axis, +x, -x, +y, -y, +z or -z (y and z mean +y and +z; orbit and light angles turn about it, "
            "the default light is in its frame)."
            if page
            else "The mesh's up axis, +x, -x, +y, -y, +z or -z (y and z mean +y and +z): views, the turntable and the "
            "default light turn with it."
        ),
        click.option(
            "--size",
            type=SIZE,
            default="512x512",
            show_default=True,
            help="Canvas width and height in pixels." if page else "Image width and height in pixels (per panel).",
        ),
        click.option(
            "--projection",
            type=click.Choice(["orthographic", "perspective"]),
            default="orthographic",
            show_default=True,
            help="Orthographic (framing as billboard) or perspective.",
        ),
        click.option(
            "--fov",
            type=click.FloatRange(0, 180, min_open=True, max_open=True),
            default=35.0,
            show_default=True,
            help="Perspective: full field of view across the shorter image side, degrees.",
        ),
        click.option(
            "--margin",
            type=click.FloatRange(0, 1),
            default=0.02,
            show_default=True,
            help="Space around the bounding sphere each side, as a fraction of its diameter.",
        ),
        click.option("--background", type=COLOR, default=None, help="Opaque background colour [default: transparent]."),
    )


def line_options(*, page: bool = False):
    """The screen-space lines of preview and view (``page``: the page's
    starting state): ``--crease-angle``, ``--outline-width``,
    ``--outline-color``, ``--no-outline``, ``--crease-lines``."""
    return stack(
        crease_angle_option(
            "Where a mesh file has no normals they are computed, not smoothed across sharper edges; "
            "--crease-lines draws the edges sharper than this."
        ),
        click.option(
            "--outline-width",
            type=click.FloatRange(0, 64, min_open=True),
            default=1.5,
            show_default=True,
            metavar="PX",
            help="Width of the outlines and crease lines, screen pixels (anti-aliased).",
        ),
        click.option(
            "--outline-color",
            type=COLOR,
            default=None,
            help="Colour of the outlines and crease lines [default: black].",
        ),
        click.option(
            "--no-outline",
            is_flag=True,
            help="Start with the screen-space outlines off (the page can turn them on)."
            if page
            else "No screen-space outlines (silhouettes, depth and normal discontinuities).",
        ),
        click.option(
            "--crease-lines",
            is_flag=True,
            help="Start with the mesh's edges sharper than --crease-angle drawn as lines where visible (the page can turn them off and on)."
            if page
            else "Also draw the mesh's edges sharper than --crease-angle as lines (the visible parts).",
        ),
    )


# -- lights and the shading options of shade, sweep, preview and view --------

#: cli.md's example light: from the upper right, in front.
DEFAULT_LIGHT = (0.3, 0.6, 1.0)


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


def line_mask_option(f):
    """--line-mask MAP, for the commands that shade a normal map."""
    return click.option(
        "--line-mask",
        "line_mask_path",
        metavar="MAP",
        default=None,
        help="Also draw the lines of a line-mask image of the normal map's size (channel 0, 1 = line, "
        "e.g. the bake's NAME.lines.png): W = min(W, 1 - mask), then edge width and colour apply.",
    )(f)


def toon_options(f):
    """The toon controls of the second wave (toonbake.shade module notes,
    "Toon controls"): shadow colour, specular and rim bands, albedo and
    occlusion maps. ``--light`` and the view are each command's own."""
    options = [
        click.option(
            "--shadow-color",
            type=COLOR,
            default=None,
            help="Multiply C by this colour where every light has N.L <= 0 [default: none].",
        ),
        click.option(
            "--specular",
            type=click.FloatRange(0, 1, min_open=True, max_open=True),
            default=None,
            metavar="T",
            help="Specular band: C = --specular-color where max over the lights of N.H > T, "
            "H = normalize(L + V) [default: none].",
        ),
        click.option(
            "--specular-color", type=COLOR, default=None, help="Colour of the specular band [default: white]."
        ),
        click.option(
            "--rim",
            type=click.FloatRange(0, 1, min_open=True),
            default=None,
            metavar="W",
            help="Rim band: C = --rim-color where 1 - N.V > 1 - W (N.V < W), after the specular band [default: none].",
        ),
        click.option("--rim-color", type=COLOR, default=None, help="Colour of the rim band [default: white]."),
        click.option(
            "--albedo",
            "albedo_path",
            metavar="MAP",
            default=None,
            help="Base colour texture (RGB display values; a linear EXR is encoded), multiplied into C; "
            "the normal map's size or its aspect ratio (sampled bilinearly at the normal map's texel centres).",
        ),
        click.option(
            "--occlusion",
            "occlusion_path",
            metavar="MAP",
            default=None,
            help="Ambient occlusion map a in [0, 1] (the bake's ao map, channel 0): the ramp coordinate becomes t a.",
        ),
    ]
    for option in reversed(options):
        f = option(f)
    return f


def shading_options(f):
    """The options of eqs. 1-5, shared by ``shade``, ``sweep``, ``preview`` and
    ``view`` (parsed by :class:`toonbake_cli.shading.Shading`)."""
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
            "--base-color",
            type=COLOR,
            default=None,
            help="Colour the built-in ramps are tinted with [default: #e8b27d].",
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
        click.option(
            "--edge-ramp", metavar="FILE", default=None, help="Edge weight ramp image, n x 1, sampled at 1 - M."
        ),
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
        depfile_option("Also write a Make depfile of what was read."),
        print_outputs_option("Print the files that would be written, and stop."),
    ]
    for option in reversed(options):
        f = option(f)
    return common_options(toon_options(f))


def human_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


class Progress:
    """Stage messages on stderr, only when stderr is a terminal and not --quiet.

    The library calls ``progress(stage)`` as each stage starts, and
    ``progress(stage, done=d, total=n)`` as a long one advances (rays,
    writing). A stage is announced only once it has run for ``delay``
    seconds (a timer thread), so quick commands print nothing; a stage with
    counts is then one line redrawn in place (at most every ``interval``
    seconds): percent done and the time left at the rate so far.
    ``stream``: where to write instead of stderr (tests).
    """

    def __init__(self, quiet: bool, *, delay: float | None = None, interval: float = 0.25, stream=None):
        self._stream = stream
        self.enabled = not quiet and (stream if stream is not None else sys.stderr).isatty()
        if delay is None:  # $TOONBAKE_PROGRESS_DELAY: seconds before a stage shows (tests on a pty set 0)
            delay = float(os.environ.get("TOONBAKE_PROGRESS_DELAY", 1.0))
        self._delay, self._interval = delay, interval
        self._lock = threading.Lock()
        self._timer: threading.Timer | None = None
        self._stage: str | None = None
        self._since = 0.0
        self._shown = False
        self._count: tuple[int, int] | None = None
        self._drawn = 0.0  # when the counted line was last drawn
        self._width = 0  # characters of the open counted line (0: none open)

    def __call__(self, stage: str, done: int | None = None, total: int | None = None) -> None:
        if not self.enabled:
            return
        if done is None or stage != self._stage:
            self.close()
            self._stage, self._since, self._shown, self._count = stage, time.monotonic(), False, None
            if self._delay <= 0:
                self._show()
            else:
                self._timer = threading.Timer(self._delay, self._show)
                self._timer.daemon = True
                self._timer.start()
        if done is not None and total:
            with self._lock:
                self._count = (done, total)
                if self._shown and time.monotonic() - self._drawn >= self._interval:
                    self._draw()

    def _echo(self, text: str, nl: bool = True) -> None:
        if self._stream is not None:
            click.echo(text, file=self._stream, nl=nl)
        else:
            click.echo(text, err=True, nl=nl)

    def _show(self) -> None:
        # The stage's one line, left open: counts and "done" redraw it.
        with self._lock:
            self._shown = True
            if self._count is not None:
                self._draw()
            else:
                line = f"toonbake: {self._stage} ..."
                self._echo(line, nl=False)
                self._width = len(line)

    def _draw(self) -> None:
        done, total = self._count
        elapsed = time.monotonic() - self._since
        line = f"toonbake: {self._stage} {100 * done / total:3.0f}%"
        if 0 < done < total:
            line += f", ETA {_duration(elapsed * (total - done) / done)}"
        self._echo("\r" + line.ljust(self._width), nl=False)
        self._width = len(line)
        self._drawn = time.monotonic()

    def close(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
        with self._lock:
            if self._shown:
                line = f"toonbake: {self._stage} done ({time.monotonic() - self._since:.1f} s)"
                self._echo(("\r" + line.ljust(self._width)) if self._width else line)
            self._timer = None
            self._shown = False
            self._width = 0


def _duration(seconds: float) -> str:
    """``12 s``, ``3 min 20 s``: an ETA rounded as a person reads it."""
    seconds = int(round(seconds))
    return f"{seconds} s" if seconds < 60 else f"{seconds // 60} min {seconds % 60:02d} s"
