"""Texture post-processing and image files: edge padding, PNG/EXR writers, a reader.

Edge padding.  A baked map holds meaningful values only inside its UV islands; the GPU's
mip chain averages texels across island borders, so every empty texel near an island must
carry the island's value or lower mip levels bleed background into it.  :func:`dilate`
copies into each empty texel the value of its nearest covered texel (exact Euclidean
distance transform, scipy.ndimage.distance_transform_edt).  :func:`padding_for` gives the
padding we ship: 16 px at 2048², scaled with the size.

Files.  Writers go through OpenImageIO to a temporary file in the destination folder and
are renamed over the destination (``os.replace``) only when complete, so a failed write
leaves neither a partial file nor the temporary one.  Output bytes depend only on the
array: no time stamps (OpenImageIO writes an EXR ``capDate`` from the clock unless
``DateTime`` is set empty; it writes no PNG ``tIME`` chunk unless asked).

Colour spaces (what OpenImageIO 3.2 writes, measured by walking the PNG chunks):

==============  =============================  ==============================================
``colorspace``  ``oiio:ColorSpace`` set        PNG chunks / EXR header
==============  =============================  ==============================================
``"sRGB"``      ``"sRGB"``                     PNG: ``sRGB``, ``gAMA`` (1/2.2), ``cHRM``.
                                               EXR: ``colorInteropID = srgb_rec709_scene``
``"linear"``    PNG ``"Raw"``,                 PNG: no ``sRGB``/``gAMA``/``cHRM``/``iCCP``.
                EXR ``"lin_rec709_scene"``     EXR: ``colorInteropID = lin_rec709_scene``
``"raw"``       ``"Raw"``                      PNG: as above.
                                               EXR: ``colorInteropID = data``
==============  =============================  ==============================================

For PNG, OpenImageIO 3.2 turns every *linear* name (``"linear"``, ``"lin_rec709"``,
``"scene_linear"``, …) into a ``gAMA`` chunk of 1.0, which viewers and engines apply, and
only ``"Raw"`` (or ``"data"``) into no colour chunk at all.  Data maps (normal, ORM,
height, masks) must carry none, so both data spellings write ``"Raw"``.  Readers
(OpenImageIO included) then *assume* sRGB for an untagged PNG: the tag is absent, not
linear; the glTF/USD material says how each slot is read.  Every PNG also gets an empty
``eXIf`` and an ``oFFs`` chunk from OpenImageIO; neither carries colour or time.

Alpha.  OpenImageIO premultiplies by the last channel of 2- and 4-channel PNGs on read and
divides on write unless ``oiio:UnassociatedAlpha`` is set; that channel is data here (a
mask map's smoothness), so the writers and :func:`read_image` set it and store the values
as given.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from .atomic import replace_via_temp

#: Padding at the reference size: 16 texels at 2048² (CONVENTIONS.md, "padding").
PADDING_AT_2048 = 16
#: Smallest padding for tiny maps: two texels keep the first mip level clean.
MIN_PADDING = 2
#: Float values may leave [0, 1] by this much from interpolation rounding; they are clipped.
RANGE_TOLERANCE = 1e-5

_COLORSPACES = ("sRGB", "linear", "raw")
# (PNG, EXR) values of ``oiio:ColorSpace`` for each ``colorspace`` argument (module notes)
_OIIO_COLORSPACE = {
    "sRGB": ("sRGB", "sRGB"),
    "linear": ("Raw", "lin_rec709_scene"),
    "raw": ("Raw", "Raw"),
}


# --------------------------------------------------------------------------- padding

def padding_for(resolution) -> int:
    """Edge padding in texels for a map of ``resolution``: ⌈max(16 · R / 2048, 2)⌉.

    Parameters
    ----------
    resolution : int or (int, int)
        Map size; for ``(H, W)`` the larger side counts.

    Returns
    -------
    int
        16 at 2048, 32 at 4096, 8 at 1024, never less than 2.
    """
    r = resolution if isinstance(resolution, (int, np.integer)) else max(resolution)
    if r < 1:
        raise ValueError(f"resolution: expected a positive size, got {resolution!r}")
    return math.ceil(max(PADDING_AT_2048 * r / 2048.0, MIN_PADDING))


def dilate(values, coverage, padding_px: float, *, fill_all: bool = False,
           background=None) -> np.ndarray:
    """Edge padding: give empty texels near islands the value of their nearest covered texel.

    Parameters
    ----------
    values : array_like
        (H, W) or (H, W, C) map, e.g. :attr:`baker.raster.Raster.values` (already
        coverage-normalised, so partially covered texels are final).
    coverage : array_like
        (H, W) coverage in [0, 1]; texels with ``coverage == 0`` are empty.
    padding_px : float
        Fill empty texels whose Euclidean distance (in texels, centre to centre) to the
        nearest covered texel is ≤ ``padding_px`` (see :func:`padding_for`).
    fill_all : bool, optional
        Fill every empty texel, however far (a whole-image Voronoi fill).
    background : scalar or (C,) array_like, optional
        Value for the empty texels beyond the padding (default: left as they are).

    Returns
    -------
    numpy.ndarray
        A new array shaped and typed like ``values``; covered texels (partial ones included)
        are unchanged, filled texels hold exact copies of their nearest covered texel (ties
        broken deterministically by scipy), texels beyond the padding keep their value.
        Without any covered texel the input is returned as a copy.
    """
    from scipy import ndimage

    values = np.asarray(values)
    coverage = np.asarray(coverage)
    if values.ndim not in (2, 3):
        raise ValueError(f"values: expected an (H, W) or (H, W, C) array, got {values.shape}")
    if coverage.shape != values.shape[:2]:
        raise ValueError(f"coverage: expected shape {values.shape[:2]} to match values, "
                         f"got {coverage.shape}")
    if not (fill_all or (np.isfinite(padding_px) and padding_px >= 0)):
        raise ValueError(f"padding_px: expected a distance ≥ 0 in texels, got {padding_px!r}")
    out = values.copy()
    empty = coverage <= 0
    if not empty.any() or empty.all():
        return out
    dist, (iy, ix) = ndimage.distance_transform_edt(empty, return_indices=True)
    fill = empty if fill_all else empty & (dist <= padding_px)
    out[fill] = values[iy[fill], ix[fill]]
    if background is not None and not fill_all:
        out[empty & ~fill] = background
    return out


# --------------------------------------------------------------------------- writers

def _check_colorspace(colorspace: str) -> str:
    if colorspace not in _COLORSPACES:
        raise ValueError(f"colorspace: expected one of {_COLORSPACES} ('sRGB' for colour maps, "
                         f"'linear'/'raw' for data maps), got {colorspace!r}")
    return colorspace


def _as_hwc(array, name: str = "array") -> np.ndarray:
    a = np.asarray(array)
    if a.ndim == 2:
        a = a[:, :, None]
    if a.ndim != 3 or a.shape[0] < 1 or a.shape[1] < 1 or not 1 <= a.shape[2] <= 4:
        raise ValueError(f"{name}: expected an (H, W) or (H, W, C) image with 1 ≤ C ≤ 4, "
                         f"got shape {np.shape(array)}")
    return a


def _quantise(a: np.ndarray, maximum: int, dtype) -> np.ndarray:
    """Round floats in [0, 1] to integers 0..maximum (ties to even, np.rint)."""
    a = a.astype(np.float64)
    if not np.all(np.isfinite(a)):
        raise ValueError("array: expected finite values, found NaN or inf")
    lo, hi = float(a.min()), float(a.max())
    if lo < -RANGE_TOLERANCE or hi > 1.0 + RANGE_TOLERANCE:
        raise ValueError(f"array: expected values in [0, 1] for an integer image, "
                         f"got [{lo:.6g}, {hi:.6g}]")
    return np.rint(np.clip(a, 0.0, 1.0) * maximum).astype(dtype)


def _write(path, pixels: np.ndarray, fmt: str, oiio_type_name: str, oiio_colorspace: str,
           extra: dict | None = None) -> None:
    """Write ``pixels`` (H, W, C) through OpenImageIO to ``path`` atomically."""
    import OpenImageIO as oiio

    path = Path(path)
    folder = path.parent if str(path.parent) else Path(".")
    h, w, c = pixels.shape
    spec = oiio.ImageSpec(w, h, c, getattr(oiio, oiio_type_name))
    spec.attribute("oiio:ColorSpace", oiio_colorspace)
    spec.attribute("DateTime", "")           # no capDate / tIME from the clock
    # the pixels are stored as given: no (un)premultiplication by a channel that OIIO
    # would take for alpha (the 4th channel of a mask map is data, not coverage)
    spec.attribute("oiio:UnassociatedAlpha", 1)
    for key, value in (extra or {}).items():
        spec.attribute(key, value)

    def fill(tmp):
        out = oiio.ImageOutput.create(fmt)
        if out is None:
            raise OSError(f"{path}: OpenImageIO has no {fmt} writer: {oiio.geterror()}")
        if not out.open(tmp, spec):
            raise OSError(f"{path}: cannot open for writing: {out.geterror()}")
        ok = out.write_image(np.ascontiguousarray(pixels))
        err = out.geterror() if not ok else ""
        if not out.close() and ok:
            ok, err = False, out.geterror()
        if not ok:
            raise OSError(f"{path}: writing the {fmt} image failed: {err}")

    replace_via_temp(path if str(path.parent) else folder / path.name, fill)


def write_png8(path, array, colorspace: str) -> None:
    """Write an 8-bit PNG.

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    array : array_like
        (H, W) or (H, W, C), C in 1..4 (grey, grey+alpha, RGB, RGBA): floats in [0, 1]
        (rounded to the nearest of 0..255; values within ``RANGE_TOLERANCE`` outside are
        clipped) or uint8 written as is.
    colorspace : {"sRGB", "linear", "raw"}
        "sRGB" for colour maps (baseColor, emissive): the PNG gets ``sRGB``/``gAMA``/``cHRM``
        chunks.  "linear" or "raw" for data maps (normal, ORM, masks): no colour chunk.

    Raises
    ------
    ValueError
        For a bad shape, dtype, range or colour space.
    OSError
        When the file cannot be written (nothing is left behind).
    """
    cs = _check_colorspace(colorspace)
    a = _as_hwc(array)
    if a.dtype != np.uint8:
        if not np.issubdtype(a.dtype, np.floating):
            raise ValueError(f"array: expected floats in [0, 1] or uint8, got {a.dtype}")
        a = _quantise(a, 255, np.uint8)
    _write(path, a, "png", "UINT8", _OIIO_COLORSPACE[cs][0])


def write_png16(path, array, colorspace: str) -> None:
    """Write a 16-bit PNG (height/depth masters).

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    array : array_like
        (H, W) or (H, W, C), C in 1..4: floats in [0, 1], rounded to the nearest of
        0..65535 (values within ``RANGE_TOLERANCE`` outside are clipped), or uint16.
    colorspace : {"sRGB", "linear", "raw"}
        As for :func:`write_png8`.
    """
    cs = _check_colorspace(colorspace)
    a = _as_hwc(array)
    if a.dtype != np.uint16:
        if not np.issubdtype(a.dtype, np.floating):
            raise ValueError(f"array: expected floats in [0, 1] or uint16, got {a.dtype}")
        a = _quantise(a, 65535, np.uint16)
    _write(path, a, "png", "UINT16", _OIIO_COLORSPACE[cs][0])


def write_exr(path, array, colorspace: str) -> None:
    """Write a 32-bit float OpenEXR (ZIP-compressed, lossless).

    Parameters
    ----------
    path : str or os.PathLike
        Destination; its folder must exist.
    array : array_like
        (H, W) or (H, W, C), C in 1..4, cast to float32 and stored exactly (channels
        Y / Y,A / R,G,B / R,G,B,A, OpenImageIO's defaults).  NaN and inf are refused.
    colorspace : {"sRGB", "linear", "raw"}
        "linear" tags ``lin_rec709_scene``, "raw" tags ``data`` (non-colour), "sRGB" leaves
        the EXR untagged (see the module notes).
    """
    cs = _check_colorspace(colorspace)
    a = _as_hwc(array)
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"array: expected a float array, got {a.dtype}")
    a = a.astype(np.float32)
    if not np.all(np.isfinite(a)):
        raise ValueError("array: expected finite values, found NaN or inf")
    _write(path, a, "openexr", "FLOAT", _OIIO_COLORSPACE[cs][1], {"compression": "zip"})


# --------------------------------------------------------------------------- reader

def read_image(path) -> tuple[np.ndarray, dict]:
    """Read an image with OpenImageIO.

    Parameters
    ----------
    path : str or os.PathLike
        Any format OpenImageIO reads.

    Returns
    -------
    pixels : numpy.ndarray
        (H, W, C) float32; integer formats are normalised to [0, 1] (8-bit v → v / 255,
        16-bit v → v / 65535), float formats returned as stored.  No colour conversion.
    attributes : dict
        The spec's metadata (``spec.extra_attribs``: e.g. ``"oiio:ColorSpace"``,
        ``"compression"``) plus ``"format"`` (OpenImageIO's format name), ``"channelnames"``
        and ``"bitdepth"`` (bits per channel of the file's pixel type).

    Raises
    ------
    OSError
        When the file cannot be opened or read.
    """
    import OpenImageIO as oiio

    config = oiio.ImageSpec()
    config.attribute("oiio:UnassociatedAlpha", 1)   # return alpha files' values as stored
    inp = oiio.ImageInput.open(str(path), config)
    if inp is None:
        raise OSError(f"{path}: cannot read the image: {oiio.geterror()}")
    try:
        spec = inp.spec()
        pixels = inp.read_image(oiio.FLOAT)
        if pixels is None:
            raise OSError(f"{path}: reading the pixels failed: {inp.geterror()}")
        attrs = {a.name: a.value for a in spec.extra_attribs}
        attrs["format"] = inp.format_name()
        attrs["channelnames"] = tuple(spec.channelnames)
        attrs["bitdepth"] = int(spec.format.size()) * 8
    finally:
        inp.close()
    pixels = np.asarray(pixels, np.float32)
    if pixels.ndim == 2:
        pixels = pixels[:, :, None]
    return pixels.reshape(spec.height, spec.width, spec.nchannels), attrs
