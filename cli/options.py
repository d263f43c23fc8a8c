"""Options and value types shared by the commands.

Each type calls ``self.fail`` on a bad value, which click reports as a usage
error (exit 2, via :func:`toonbake_cli.main.main`).
"""

from __future__ import annotations

import math
import re
import sys
import threading
import time

import click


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
            self.fail(str(error).split(": ", 1)[1], param, ctx)


def up_option(help: str):
    """The ``--up`` axis option of billboard, preview, sweep, view and export."""
    return click.option("--up", type=UP_AXIS, default="y", show_default=True, metavar=UP_AXIS.name, help=help)


VECTOR = VectorType()
UP_AXIS = UpAxisType()
LIGHT = LightType()
COLOR = ColorType()
EDGE_STEP = EdgeStepType()
BYTE_SIZE = ByteSizeType()


def quiet_option(f):
    return click.option("--quiet", "-q", is_flag=True, help="Print nothing but errors.")(f)


def debug_option(f):
    return click.option(
        "--debug", is_flag=True, expose_value=False, help="Show the Python traceback of a failure."
    )(f)


def common_options(f):
    """--quiet and --debug, on every command."""
    return quiet_option(debug_option(f))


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
        click.option("--specular-color", type=COLOR, default=None, help="Colour of the specular band [default: white]."),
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


def human_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB", "TiB"):
        if n < 1024 or unit == "TiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


class Progress:
    """Stage messages on stderr, only when stderr is a terminal and not --quiet.

    The library calls ``progress(stage)`` as each stage starts. A stage is
    announced only once it has run for about a second (a timer thread), so
    quick commands print nothing.
    """

    def __init__(self, quiet: bool):
        self.enabled = not quiet and sys.stderr.isatty()
        self._timer: threading.Timer | None = None
        self._stage: str | None = None
        self._since = 0.0
        self._shown = False

    def __call__(self, stage: str) -> None:
        if not self.enabled:
            return
        self.close()
        self._stage, self._since, self._shown = stage, time.monotonic(), False
        self._timer = threading.Timer(1.0, self._show)
        self._timer.daemon = True
        self._timer.start()

    def _show(self) -> None:
        self._shown = True
        click.echo(f"toonbake: {self._stage} ...", err=True)

    def close(self) -> None:
        if self._timer is not None:
            self._timer.cancel()
            if self._shown:
                click.echo(f"toonbake: {self._stage} done ({time.monotonic() - self._since:.1f} s)", err=True)
        self._timer = None
