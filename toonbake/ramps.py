"""1D ramps: the paper's shade map and edge map, built in or read from images.

A :class:`Ramp` is a row of ``n`` texels sampled at a coordinate ``t`` in
[0, 1] (../docs/method.md, "Ramp sampling"):

* ``nearest``: texel ``min(floor(t n), n - 1)``;
* ``linear``: GPU-style, texel centres at ``(k + 0.5) / n``, clamped to the
  end texels.

Colour space
    Ramp values are *display* values (sRGB-encoded), used exactly as stored,
    as the paper's fragment program samples its ramp texture. A PNG ramp is
    therefore "what the artist paints is what they get": with the nearest
    filter a shaded PNG holds the ramp's texel values times the edge weight.
    Only an EXR output converts to linear (:mod:`toonbake.shade`). Ramp files
    of any format are used as stored; the built-in colours are display values.

Built-in shade ramps (``base`` is the colour they are tinted with)
    ``two-tone``
        Lit colour and shadow colour, the shadow where N.L <= 0 (backface
        shadowing: Lake et al. 2000, Decaudin 1996). With the default
        ``clamp`` mapping every N.L <= 0 lands on texel 0, so texel 0 is the
        shadow and texels 1.. are lit: the terminator sits at
        N.L = 1/1024 (one ramp texel).
    ``three-tone``
        Shadow (N.L <= 0), mid tone (0 < N.L < 0.5), lit (N.L >= 0.5).
    ``cool-warm``
        Gooch et al. 1998: ``k_cool = k_blue + alpha k_d``,
        ``k_warm = k_yellow + beta k_d`` with ``k_blue = (0, 0, b)``,
        ``k_yellow = (y, y, 0)``, ``b = y = 0.4``, ``alpha = 0.2``,
        ``beta = 0.6``, ``k_d = base``; the colour is
        ``t k_warm + (1 - t) k_cool``, warm towards the light. It needs the
        ``half`` mapping ``t = (1 + N.L) / 2`` to reach its cool end, so its
        :attr:`Ramp.ndl` is ``"half"``.

Edge ramps
    One channel (a weight) or three (a tinted weight; C' = C x W per
    channel). The built-in :func:`step_edge` is 0 where ``M > threshold`` and
    1 elsewhere, on 1000 texels so that decimal thresholds are exact.
"""

from __future__ import annotations

import os
from dataclasses import dataclass

import numpy as np

from toonbake.errors import InputError, OptionError

FILTERS = ("nearest", "linear")
NDL_MAPPINGS = ("clamp", "half")

#: The colour the built-in ramps are tinted with unless told otherwise
#: (display sRGB values): a light clay, #e8b27d.
DEFAULT_BASE_COLOR = (0xE8 / 255, 0xB2 / 255, 0x7D / 255)

#: Texels of the built-in shade ramps (fine enough that the linear filter
#: only anti-aliases the band edges).
BUILTIN_SIZE = 1024

#: Texels of the built-in edge ramp: thresholds are exact to 1/1000 in M.
EDGE_SIZE = 1000

#: Where the built-in edge ramp turns from dark to 1, in units of M
#: (equation 2). A crease of angle a across a texel row gives M up to about
#: sin(a/2)/3 (so 12 degrees and sharper are outlined, also when a bake's
#: supersampling splits a 25-degree crease over two texels), while smooth
#: relief stays well below: baked test maps (a sine relief, an icosphere,
#: billboards of spot and homer) have 99.9% of their texels under 0.012,
#: and 8-bit quantisation adds at most 0.004.
DEFAULT_EDGE_THRESHOLD = 0.03

#: Gooch et al. 1998's constants.
GOOCH = {"b": 0.4, "y": 0.4, "alpha": 0.2, "beta": 0.6}


@dataclass(frozen=True, eq=False)
class Ramp:
    """A row of texels sampled at ``t`` in [0, 1].

    ``values`` : ``(n, C)`` float32, read-only; ``C`` is 3 for a shade ramp,
    1 or 3 for an edge ramp. ``ndl`` is the N.L-to-``t`` mapping the ramp was
    designed for (``"clamp"`` or ``"half"``); ``name`` says where it came from.
    """

    values: np.ndarray
    name: str = ""
    ndl: str = "clamp"

    def __post_init__(self) -> None:
        values = np.array(self.values, dtype=np.float32)
        if values.ndim == 1:
            values = values[:, None]
        if values.ndim != 2 or values.shape[0] < 1 or values.shape[1] not in (1, 3):
            raise ValueError(f"ramp values must be (n, 1) or (n, 3), not {values.shape}")
        if not np.all(np.isfinite(values)):
            raise ValueError("ramp values must be finite")
        if self.ndl not in NDL_MAPPINGS:
            raise ValueError(f"ndl must be one of {NDL_MAPPINGS}, not {self.ndl!r}")
        values.setflags(write=False)
        object.__setattr__(self, "values", values)

    @property
    def size(self) -> int:
        return self.values.shape[0]

    @property
    def channels(self) -> int:
        return self.values.shape[1]


def check_filter(filter: str) -> str:
    if filter not in FILTERS:
        raise OptionError("filter", f"{filter!r} is not one of {', '.join(FILTERS)}")
    return filter


def texel_position(x: np.ndarray, n: int, filter: str):
    """Where the texel position ``x = t n`` (float32, finite, any value:
    clamping t to [0, 1] is clamping x to [0, n]) falls on an ``n``-texel
    row. ``x`` is overwritten.

    ``nearest`` -> ``index`` (intp), ``min(floor(x), n - 1)`` clamped at 0;
    ``linear`` -> ``(index, fraction)`` such that the sample is
    ``v[index] + fraction * (v[index + 1] - v[index])`` (``fraction`` is 0
    wherever ``index + 1`` would fall off the row, so the clamp to the end
    texels needs no second index).
    """
    if filter == "nearest":
        # Truncation is floor for x >= 0; x < 0 ends at 0 either way.
        index = x.astype(np.intp)
        np.clip(index, 0, n - 1, out=index)
        return index
    check_filter(filter)
    # Texel centres at (k + 0.5)/n: x - 0.5 is the position in texel-centre
    # units; clamping it to [0, n-1] is the GPU's clamp-to-edge.
    x -= np.float32(0.5)
    np.clip(x, 0.0, n - 1, out=x)
    index = x.astype(np.intp)
    x -= index
    return index, x


def gather(table: np.ndarray, index: np.ndarray) -> np.ndarray:
    """``table[index]`` for a ``(n, C)`` float32 table: ``index.shape + (C,)``.

    Rows of four float32 are gathered as one complex128 element each, which
    numpy moves about three times faster than a row of floats.
    """
    table = np.ascontiguousarray(table, dtype=np.float32)
    if table.shape[1] == 4:
        packed = table.view(np.complex128).reshape(-1)
        return np.take(packed, index).view(np.float32).reshape(index.shape + (4,))
    if table.shape[1] == 1:
        return np.take(table[:, 0], index)[..., None]
    return np.take(table, index, axis=0)


def sample_position(table: np.ndarray, x: np.ndarray, filter: str, deltas: np.ndarray | None = None) -> np.ndarray:
    """Sample an ``(n, C)`` table at texel positions ``x = t n`` (consumed:
    see :func:`texel_position`); ``deltas`` (as :func:`table_deltas` makes
    them) may be passed in to save recomputing them."""
    coords = texel_position(x, table.shape[0], filter)
    if filter == "nearest":
        return gather(table, coords)
    index, fraction = coords
    if deltas is None:
        deltas = table_deltas(table)
    out = gather(deltas, index)
    out *= fraction[..., None]
    out += gather(table, index)
    return out


def sample_table(table: np.ndarray, t: np.ndarray, filter: str) -> np.ndarray:
    """Sample an ``(n, C)`` table at ``t`` (any shape; clamped to [0, 1])."""
    check_filter(filter)
    x = np.clip(np.asarray(t, dtype=np.float32), 0.0, 1.0)
    x *= np.float32(table.shape[0])
    return sample_position(table, x, filter)


def table_deltas(table: np.ndarray) -> np.ndarray:
    """``table[k+1] - table[k]``, zero for the last row (linear sampling)."""
    deltas = np.zeros_like(table, dtype=np.float32)
    deltas[:-1] = table[1:] - table[:-1]
    return deltas


def sample(ramp: Ramp, t: np.ndarray, *, filter: str = "nearest") -> np.ndarray:
    """Sample ``ramp`` at ``t`` (any shape): ``t.shape + (C,)`` float32."""
    check_filter(filter)
    return sample_table(ramp.values, np.asarray(t, dtype=np.float32), filter)


def _color(base) -> np.ndarray:
    base = np.asarray(base, dtype=np.float32).reshape(-1)
    if base.shape != (3,) or not np.all((base >= 0) & (base <= 1)):
        raise OptionError("base_color", "must be three values in [0, 1]")
    return base


def bands(colors, starts, *, n: int = BUILTIN_SIZE, name: str = "", ndl: str = "clamp") -> Ramp:
    """A banded ramp: ``colors[i]`` from texel ``round(starts[i] * n)`` on
    (``starts[0]`` must be 0)."""
    colors = np.asarray(colors, dtype=np.float32)
    first = np.round(np.asarray(starts, dtype=np.float64) * n).astype(int)
    band = np.searchsorted(first, np.arange(n), side="right") - 1
    return Ramp(colors[band], name=name, ndl=ndl)


def two_tone(base=DEFAULT_BASE_COLOR, *, shadow: float = 0.5) -> Ramp:
    """Lit ``base`` where N.L > 0, ``shadow * base`` where N.L <= 0."""
    base = _color(base)
    return bands([shadow * base, base], [0.0, 1.0 / BUILTIN_SIZE], name="two-tone")


def three_tone(base=DEFAULT_BASE_COLOR, *, shadow: float = 0.45, mid: float = 0.72, lit_from: float = 0.5) -> Ramp:
    """Shadow (N.L <= 0), mid tone, and lit from N.L >= ``lit_from``."""
    base = _color(base)
    return bands([shadow * base, mid * base, base], [0.0, 1.0 / BUILTIN_SIZE, lit_from], name="three-tone")


def cool_warm(base=DEFAULT_BASE_COLOR, *, b=GOOCH["b"], y=GOOCH["y"], alpha=GOOCH["alpha"], beta=GOOCH["beta"]) -> Ramp:
    """Gooch et al. 1998's cool-to-warm tones, tabulated at the texel centres
    (so the linear filter reproduces the formula exactly inside the row)."""
    k_d = _color(base).astype(np.float64)
    k_cool = np.array([0.0, 0.0, b]) + alpha * k_d
    k_warm = np.array([y, y, 0.0]) + beta * k_d
    t = (np.arange(BUILTIN_SIZE) + 0.5) / BUILTIN_SIZE
    values = t[:, None] * k_warm + (1.0 - t[:, None]) * k_cool
    return Ramp(np.clip(values, 0.0, 1.0), name="cool-warm", ndl="half")


BUILTINS = {"two-tone": two_tone, "three-tone": three_tone, "cool-warm": cool_warm}


def builtin(name: str, *, base_color=DEFAULT_BASE_COLOR) -> Ramp:
    """A built-in shade ramp by name (:data:`BUILTINS`)."""
    try:
        make = BUILTINS[name]
    except KeyError:
        raise OptionError("ramp", f"unknown ramp {name!r}; built-ins are {', '.join(BUILTINS)}") from None
    return make(base_color)


def as_ramp(ramp, *, base_color=DEFAULT_BASE_COLOR) -> Ramp:
    """A shade ramp from what a caller holds, without reading files.

    Parameters
    ----------
    ramp : Ramp, str or array_like
        A :class:`Ramp` (returned as is), a built-in name (:data:`BUILTINS`,
        tinted with ``base_color``) or the ramp's texels: ``(n, 3)``, or an
        ``n x 1`` / packed ``n x 2`` image ``(1|2, n, C)`` (:func:`from_pixels`;
        a packed image's edge row is dropped here: :func:`choose` keeps it).
    base_color : sequence of 3 floats
        Display RGB in [0, 1] for a built-in name.

    Returns
    -------
    Ramp
        The shade ramp. OptionError for an unknown name.

    Examples
    --------
    >>> from toonbake.ramps import as_ramp
    >>> as_ramp("three-tone").name, as_ramp("cool-warm").ndl
    ('three-tone', 'half')
    >>> as_ramp([[0.1, 0.1, 0.2], [0.9, 0.8, 0.7]]).size
    2
    """
    if isinstance(ramp, Ramp):
        return ramp
    if isinstance(ramp, str):
        return builtin(ramp, base_color=base_color)
    pixels = np.asarray(ramp, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[None]
    return from_pixels(pixels, source="ramp")[0]


def step_edge(threshold: float = DEFAULT_EDGE_THRESHOLD) -> Ramp:
    """The built-in edge ramp: 0 where ``M > threshold``, 1 elsewhere.

    It is sampled at ``t = 1 - M``: texels ``k < round((1 - threshold) n)``
    are dark. ``threshold`` is in (0, 1], rounded to 1/1000.
    """
    if not (0.0 < threshold <= 1.0):
        raise OptionError("edge_threshold", f"must be in (0, 1], not {threshold:g}")
    dark = int(round((1.0 - threshold) * EDGE_SIZE))
    values = np.ones(EDGE_SIZE, dtype=np.float32)
    values[:dark] = 0.0
    return Ramp(values, name=f"step({threshold:g})")


def from_pixels(pixels: np.ndarray, *, source: str, packed_ok: bool = True) -> tuple[Ramp, Ramp | None]:
    """Ramps from an image's pixels ``(H, W, C)``.

    ``H == 1``: one shade ramp of ``W`` texels. ``H == 2`` (the paper's packed
    form, only if ``packed_ok``): row 0 shade, row 1 edge weights. Grey images
    give grey ramps; an edge row whose R, G, B agree becomes one channel.
    Alpha is ignored. Raises InputError naming ``source``.
    """
    pixels = np.asarray(pixels, dtype=np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    height, width, channels = pixels.shape
    allowed = "n x 1 or n x 2 (row 0 shade, row 1 edge)" if packed_ok else "n x 1"
    if height not in ((1, 2) if packed_ok else (1,)):
        raise InputError(f"{source}: a ramp image must be {allowed} texels, not {width} x {height}")
    if not np.all(np.isfinite(pixels)):
        raise InputError(f"{source}: the ramp holds NaN or infinite values")
    rgb = pixels[:, :, :3] if channels >= 3 else np.repeat(pixels[:, :, :1], 3, axis=2)
    name = os.path.basename(source)
    edge = _weights(rgb[1], f"{name} (row 1)") if height == 2 else None
    return Ramp(rgb[0], name=name), edge


def _weights(row: np.ndarray, name: str) -> Ramp:
    """An edge ramp from an ``(n, 3)`` row: one channel where R = G = B."""
    return Ramp(row[:, :1] if np.all(row == row[:, :1]) else row, name=name)


def load(path: str | os.PathLike, *, packed_ok: bool = True) -> tuple[Ramp, Ramp | None]:
    """Read a ramp image file (see :func:`from_pixels`)."""
    from toonbake.imageio import read_image

    path = os.fspath(path)
    return from_pixels(read_image(path).pixels, source=path, packed_ok=packed_ok)


def load_edge(path: str | os.PathLike) -> Ramp:
    """Read an ``n x 1`` edge ramp image file."""
    shade, _ = load(path, packed_ok=False)
    return _weights(shade.values, shade.name)


@dataclass(frozen=True, eq=False)
class RampChoice:
    """The ramps a shading uses, and the files they were read from."""

    shade: Ramp
    edge: Ramp | None
    files: tuple[str, ...]


def choose(
    ramp: str = "two-tone",
    *,
    base_color=None,
    edge_ramp: str | None = None,
    edge_threshold: float | None = None,
    no_edges: bool = False,
) -> RampChoice:
    """Resolve the shade and edge ramps from option values (reads ramp files).

    ``ramp`` is a built-in name or an image file (n x 1, or n x 2 packed).
    The edge ramp is, in order: none (``no_edges``); ``edge_ramp`` (an n x 1
    file); the built-in step at ``edge_threshold`` when given; the packed
    ramp's row 1; the built-in step at :data:`DEFAULT_EDGE_THRESHOLD`.
    Contradictory combinations raise OptionError.
    """
    if no_edges and (edge_ramp is not None or edge_threshold is not None):
        given = "edge_ramp" if edge_ramp is not None else "edge_threshold"
        raise OptionError(given, "contradicts --no-edges")
    if edge_ramp is not None and edge_threshold is not None:
        raise OptionError("edge_threshold", "applies to the built-in edge ramp, not to --edge-ramp FILE")
    files: list[str] = []
    if ramp in BUILTINS:
        shade, packed_edge = builtin(ramp, base_color=DEFAULT_BASE_COLOR if base_color is None else base_color), None
    elif os.path.isfile(ramp):
        if base_color is not None:
            raise OptionError("base_color", f"tints the built-in ramps only, not the image {ramp}")
        shade, packed_edge = load(ramp)
        files.append(ramp)
    else:
        raise OptionError("ramp", f"{ramp!r} is neither a built-in ramp ({', '.join(BUILTINS)}) nor an existing file")
    if no_edges:
        edge = None
    elif edge_ramp is not None:
        edge = load_edge(edge_ramp)
        files.append(edge_ramp)
    elif edge_threshold is not None or packed_edge is None:
        edge = step_edge(DEFAULT_EDGE_THRESHOLD if edge_threshold is None else edge_threshold)
    else:
        edge = packed_edge
    return RampChoice(shade=shade, edge=edge, files=tuple(files))
