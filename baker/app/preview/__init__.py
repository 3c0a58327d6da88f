"""Turntable preview of a baked asset: ``views`` lit renders side by side in one PNG.

:func:`render_preview` reads the first textured triangle mesh of a ``.glb`` / ``.gltf`` /
``.usda`` / ``.usdc`` / ``.usdz`` (:mod:`.scene`, through the shared readers of
:mod:`baker.formats`), draws it offscreen (:mod:`.render`) and writes the strip
(``size`` high, ``size * views`` wide), sRGB-encoded on the CPU and quantised by
:func:`baker.formats.images.write_png8`.  The same file gives the same PNG bytes.

Errors: :class:`PreviewError` (a ``ValueError``) names the file for a missing, unreadable
or unsupported file; :class:`baker.pipeline.raster.EGLUnavailable` propagates when no GL
context can be made.

A tileable material (``crackbake bake --tile``, glTF or USD) is shown as its tile repeated
3 × 3 on a plane, seen from :data:`TILE_ELEVATION_DEG` above the horizon instead of the
turntable's 15°: from that low the far tiles are a sliver and the repeat cannot be seen.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from baker.formats.images import write_png8

from .render import BACKGROUND, ELEVATION_DEG, render_views
from .scene import PreviewError, Scene, load_scene, repeat_tile

#: How many times a tileable material's tile is shown per side.
TILE_REPEAT = 3
#: Camera elevation for a tile, degrees: high enough that all nine tiles are seen nearly
#: face on (the far row about 4/5 the height of the near one; at 15° the plane is a band
#: an eighth of the view), low enough that the lit relief still reads.
TILE_ELEVATION_DEG = 60.0

__all__ = ["BACKGROUND", "PreviewError", "Scene", "encode_srgb", "load_scene", "render_preview"]


def encode_srgb(linear: np.ndarray) -> np.ndarray:
    """Linear values → sRGB-encoded floats in [0, 1] (IEC 61966-2-1), float64."""
    x = np.clip(np.asarray(linear, np.float64), 0.0, 1.0)
    return np.where(x <= 0.0031308, 12.92 * x, 1.055 * np.power(x, 1.0 / 2.4) - 0.055)


def render_preview(path, out_png, *, size: int = 512, views: int = 4) -> Path:
    """Render a baked asset from ``views`` azimuths side by side into one sRGB PNG.

    Parameters
    ----------
    path : str or os.PathLike
        A ``.glb``, ``.gltf``, ``.usda``, ``.usdc`` or ``.usdz`` asset.
    out_png : str or os.PathLike
        Destination PNG; its folder must exist.
    size : int
        Edge of one view in pixels (16 … the GL's largest renderbuffer / 2).
    views : int
        Number of views (≥ 1); the image is ``size`` high and ``size * views`` wide.

    Returns
    -------
    pathlib.Path
        ``out_png``.

    Raises
    ------
    PreviewError
        When the asset is missing, unreadable or unsupported (the message names it).
    ValueError
        For a bad ``size`` or ``views``.
    baker.pipeline.raster.EGLUnavailable
        When no headless OpenGL context can be created.
    """
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 16:
        raise ValueError(f"size: expected an integer ≥ 16, got {size!r}")
    if isinstance(views, bool) or not isinstance(views, (int, np.integer)) or views < 1:
        raise ValueError(f"views: expected an integer ≥ 1, got {views!r}")
    scene = load_scene(Path(path))
    elevation = ELEVATION_DEG
    if "tile" in scene.extras:  # a tileable material: its tile repeated 3 × 3, from above
        scene = repeat_tile(scene, TILE_REPEAT)
        elevation = TILE_ELEVATION_DEG
    linear = render_views(scene, int(size), int(views), elevation)
    out = Path(out_png)
    write_png8(out, encode_srgb(linear), "sRGB")
    return out
