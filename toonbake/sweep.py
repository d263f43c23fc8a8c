"""Animated light sweeps (the paper's Fig. 6): the light circles the up axis.

Frame ``k`` of ``N`` lights from azimuth ``a_k = start + 360 k / N`` degrees
at elevation ``E`` degrees (../docs/cli.md):

* up = y: ``L = (cos E sin a, sin E, cos E cos a)``
* up = z: ``L = (cos E sin a, -cos E cos a, sin E)``

and for any up axis (:data:`toonbake.conventions.UP_AXES`)
``L = cos E sin a R + sin E U + cos E cos a F`` in its up frame (R, U, F)
(:mod:`toonbake.conventions`, "Up axes"): the y formula's components placed
and signed, so y and z give exactly the values above.

Each frame is exactly :func:`toonbake.shade.shade` with that light: the
light-independent work (:func:`toonbake.toon.prepare`) is done once, each
frame is a dot product and a ramp lookup, and frames are shaded and encoded
on a thread pool (numpy and OpenImageIO's PNG and EXR writers release the
GIL, so two frames go at once on two cores).

Toon controls (:mod:`toonbake.toon` module notes, "Toon controls"): the
moving light has intensity 1; ``fixed_lights`` (``sweep --light``, each
``X,Y,Z`` or ``X,Y,Z,I``) join every frame unchanged, so frame ``k`` is
``shade`` with the lights ``[L_k] + fixed_lights``. The view vector of the
specular and rim bands is fixed too (:func:`front_view`: by default the
direction of azimuth 0, elevation 0 for the up axis), so a sweep shows the
bands move with the light as a fixed camera would see them.

Frame files are named by a printf-style pattern with one frame field,
``%d`` or ``%0Nd`` (``%%`` is a literal ``%``): ``out/rock.%04d.png``.
"""

from __future__ import annotations

import math
import os
import re
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

from toonbake.camera import view_direction
from toonbake.errors import OptionError
from toonbake.imageio import write_shaded
from toonbake.toon import Prepared, shade_prepared

_FIELD = re.compile(r"%(%|0?\d*d)")


@dataclass(frozen=True)
class SweepLight:
    """One frame's light: azimuth and elevation in degrees, unit ``light``."""

    index: int
    azimuth: float
    elevation: float
    light: tuple[float, float, float]


def light_direction(azimuth: float, elevation: float, up: str = "y") -> tuple[float, float, float]:
    """The unit light direction of cli.md's sweep formula (degrees): the
    view direction (:func:`toonbake.camera.view_direction`) with plain
    sines and cosines, as the sidecars have always recorded them."""
    return tuple(float(x) for x in view_direction(azimuth, elevation, up, snap=False))


def front_view(up: str = "y") -> tuple[float, float, float]:
    """The default view vector of an atlas with up axis ``up``: the
    direction of azimuth 0, elevation 0, the front F ((0, 0, 1) for y, (0, -1, 0) for z)."""
    return light_direction(0.0, 0.0, up)


def sweep_lights(frames: int, *, elevation: float, start_azimuth: float = 0.0, up: str = "y") -> list[SweepLight]:
    """The ``frames`` lights of a sweep, in order."""
    if not isinstance(frames, int) or frames < 1:
        raise OptionError("frames", f"must be 1 or more, not {frames}")
    if not (math.isfinite(elevation) and -90.0 <= elevation <= 90.0):
        raise OptionError("elevation", f"must be in [-90, 90] degrees, not {elevation}")
    if not math.isfinite(start_azimuth):
        raise OptionError("start_azimuth", f"must be a finite number of degrees, not {start_azimuth}")
    out = []
    for k in range(frames):
        azimuth = start_azimuth + 360.0 * k / frames
        out.append(SweepLight(k, azimuth, elevation, light_direction(azimuth, elevation, up)))
    return out


def check_pattern(pattern: str, *, param: str = "pattern") -> str:
    """Check that ``pattern`` holds exactly one frame field; returns it."""
    fields = [m.group(1) for m in _FIELD.finditer(pattern) if m.group(1) != "%"]
    if len(fields) != 1:
        what = "no frame field" if not fields else f"{len(fields)} frame fields"
        raise OptionError(param, f"{pattern!r} has {what}; put one like %04d where the frame number goes")
    stripped = _FIELD.sub("", pattern)
    if "%" in stripped:
        raise OptionError(param, f"{pattern!r}: a '%' that is not a frame field (%d, %04d) or %%")
    return pattern


def frame_path(pattern: str, index: int) -> str:
    """The file of frame ``index`` (``pattern`` as :func:`check_pattern` accepts)."""
    return pattern % index


def sidecar_path(pattern: str) -> str:
    """Default JSON sidecar of a sweep: the pattern's name up to the frame
    field, without trailing separators, plus ``.sweep.json``
    (``out/rock.%04d.png`` -> ``out/rock.sweep.json``)."""
    folder, name = os.path.split(pattern)
    stem = _FIELD.split(name, maxsplit=1)[0].replace("%%", "%").rstrip("._- ")
    return os.path.join(folder, f"{stem or 'sweep'}.sweep.json")


def render_frames(
    prepared: Prepared,
    lights: list[SweepLight],
    paths: list[str],
    *,
    ramp,
    filter: str = "nearest",
    ndl: str | None = None,
    bits: int,
    preview=None,
    jobs: int | None = None,
    progress=None,
    fixed_lights=(),
    **toon,
) -> list:
    """Shade and write every frame (``paths[k]`` gets frame ``k``), ``jobs``
    frames at a time (default: one per core).

    ``preview`` : optional ``rgba -> small array`` applied to each frame;
    the results come back in frame order (for sheets and animations), else
    a list of None. ``progress(done, total)`` is called as frames finish.
    ``fixed_lights`` : lights (``X,Y,Z`` or ``X,Y,Z,I``) added to every
    frame's moving light; ``toon`` : the toon controls of
    :func:`toonbake.toon.shade_prepared` (view, albedo, occlusion,
    shadow_color, specular, specular_color, rim, rim_color).
    """
    if len(paths) != len(lights):
        raise ValueError("one path per light")
    jobs = max(1, jobs or os.cpu_count() or 1)

    def one(k: int):
        light = [tuple(lights[k].light), *map(tuple, fixed_lights)]
        rgba = shade_prepared(prepared, light, ramp=ramp, filter=filter, ndl=ndl, jobs=1, **toon)
        write_shaded(paths[k], rgba, bits=bits)
        return None if preview is None else preview(rgba)

    results = [None] * len(lights)
    if jobs == 1:
        for k in range(len(lights)):
            results[k] = one(k)
            if progress:
                progress(k + 1, len(lights))
        return results
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        futures = [pool.submit(one, k) for k in range(len(lights))]
        try:
            for k, future in enumerate(futures):
                results[k] = future.result()
                if progress:
                    progress(k + 1, len(lights))
        except BaseException:
            for future in futures:
                future.cancel()
            raise
    return results


def relative_path(path: str | None, folder: str) -> str | None:
    """``path`` relative to ``folder``, with forward slashes (None stays None)."""
    return None if path is None else os.path.relpath(path, folder).replace(os.sep, "/")


def sidecar(lights: list[SweepLight], paths: list[str], *, relative_to: str) -> list[dict]:
    """The frames part of the JSON sidecar: file (relative to the sidecar's
    folder), azimuth, elevation and light direction of each frame."""
    return [
        {
            "index": light.index,
            "file": relative_path(path, relative_to),
            "azimuth": light.azimuth,
            "elevation": light.elevation,
            "light": list(light.light),
        }
        for light, path in zip(lights, paths)
    ]


# toonbake.sweep(...) calls toonbake.api.sweep (see toonbake/__init__.py, "Public API").
__import__("toonbake")._callable_stage(__name__)
