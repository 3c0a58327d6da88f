"""Image files: the only module that imports OpenImageIO.

Writers: 8-bit PNG (:func:`write_png8`), 16-bit PNG (:func:`write_png16`) and 32-bit float
OpenEXR (:func:`write_exr`), each through a temporary file in the destination folder that
is renamed over the destination (``os.replace``) only when complete, so a failed write
leaves neither a partial file nor the temporary one (:mod:`baker.formats.atomic`).  Output
bytes depend only on the array: no time stamps (OpenImageIO writes an EXR ``capDate`` from
the clock unless ``DateTime`` is set empty; it writes no PNG ``tIME`` chunk unless asked).
:func:`write_image` picks the writer by an encoding name (``"png8"``, ``"png16"``,
``"exr"``); :func:`stored_values` gives, without writing anything, the values a reader
gets back from such a file.

Readers: :func:`read_image` (any file OpenImageIO reads, as float32), :func:`decode_image`
(encoded bytes, e.g. an image embedded in a GLB), :func:`read_grayscale` (intensity, for
image-driven stress).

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
height, masks) must carry none (docs/conventions.md, "colour spaces"), so both data
spellings write ``"Raw"``.  Readers (OpenImageIO included) then *assume* sRGB for an
untagged PNG: the tag is absent, not linear; the glTF/USD material says how each slot is
read.  Every PNG also gets an empty ``eXIf`` and an ``oFFs`` chunk from OpenImageIO;
neither carries colour or time.

Alpha.  OpenImageIO premultiplies by the last channel of 2- and 4-channel PNGs on read and
divides on write unless ``oiio:UnassociatedAlpha`` is set; that channel is data here (a
mask map's smoothness), so the writers and :func:`read_image` set it and store the values
as given.
"""

from __future__ import annotations

import math
import os
import tempfile
from pathlib import Path

import numpy as np

from .atomic import replace_via_temp

#: Encodings :func:`write_image` knows: file suffix and the integer maximum (None: float).
ENCODINGS = {"png8": (".png", 255), "png16": (".png", 65535), "exr": (".exr", None)}
#: Float values may leave [0, 1] by this much from interpolation rounding; they are clipped.
RANGE_TOLERANCE = 1e-5

_COLORSPACES = ("sRGB", "linear", "raw")
# (PNG, EXR) values of ``oiio:ColorSpace`` for each ``colorspace`` argument (module notes)
_OIIO_COLORSPACE = {
    "sRGB": ("sRGB", "sRGB"),
    "linear": ("Raw", "lin_rec709_scene"),
    "raw": ("Raw", "Raw"),
}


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
    """Round floats in [0, 1] to integers 0..maximum (ties to even, np.rint), in float64:
    ``rint(clip(a, 0, 1) · maximum)``, computed as ``rint(clip(a · maximum, 0, maximum))``
    in place (the same numbers, two passes over the image fewer)."""
    lo, hi = float(np.min(a)), float(np.max(a))  # NaN propagates; ±inf fails the range
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise ValueError("array: expected finite values, found NaN or inf")
    if lo < -RANGE_TOLERANCE or hi > 1.0 + RANGE_TOLERANCE:
        raise ValueError(f"array: expected values in [0, 1] for an integer image, "
                         f"got [{lo:.6g}, {hi:.6g}]")
    x = np.multiply(a, float(maximum), dtype=np.float64)
    np.clip(x, 0.0, float(maximum), out=x)
    return np.rint(x, out=x).astype(dtype)


#: PNG row filter: "up" (libpng's PNG_FILTER_UP) instead of libpng's adaptive choice among
#: all five per row, which is what costs the time: encoding a 2048² tile's nine maps
#: 1.56 → 0.89 s, files within 1 % of the adaptive sizes (maps 2.83 vs 2.86 MB, a photo
#: texture 0.69 vs 0.67 MB; "none" is faster still but +40 % on photos).  Lossless either way.
PNG_FILTER_UP = 0x20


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


def _integer_pixels(array, maximum: int, dtype) -> np.ndarray:
    """(H, W, C) integers of an 8-/16-bit image: floats in [0, 1] quantised, ``dtype``
    passed through, anything else refused."""
    a = _as_hwc(array)
    if a.dtype == dtype:
        return a
    if not np.issubdtype(a.dtype, np.floating):
        raise ValueError(f"array: expected floats in [0, 1] or {np.dtype(dtype).name}, "
                         f"got {a.dtype}")
    return _quantise(a, maximum, dtype)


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
    _write(path, _integer_pixels(array, 255, np.uint8), "png", "UINT8", _OIIO_COLORSPACE[cs][0],
           {"png:filter": PNG_FILTER_UP})


def write_png16(path, array, colorspace: str) -> None:
    """Write a 16-bit PNG (height/depth masters): as :func:`write_png8`, with floats in
    [0, 1] rounded to the nearest of 0..65535, or uint16 written as is."""
    cs = _check_colorspace(colorspace)
    _write(path, _integer_pixels(array, 65535, np.uint16), "png", "UINT16",
           _OIIO_COLORSPACE[cs][0], {"png:filter": PNG_FILTER_UP})


def write_exr(path, array, colorspace: str) -> None:
    """Write a 32-bit float OpenEXR (ZIP-compressed, lossless): as :func:`write_png8`, with
    the values cast to float32 and stored exactly (channels Y / Y,A / R,G,B / R,G,B,A,
    OpenImageIO's defaults; NaN and inf refused); ``colorspace`` "linear" tags
    ``lin_rec709_scene``, "raw" tags ``data`` (non-colour), "sRGB" leaves it untagged."""
    cs = _check_colorspace(colorspace)
    a = _as_hwc(array)
    if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
        raise ValueError(f"array: expected a float array, got {a.dtype}")
    a = a.astype(np.float32)
    if not np.all(np.isfinite(a)):
        raise ValueError("array: expected finite values, found NaN or inf")
    _write(path, a, "openexr", "FLOAT", _OIIO_COLORSPACE[cs][1], {"compression": "zip"})


_WRITERS = {"png8": write_png8, "png16": write_png16, "exr": write_exr}


def write_image(path, array, encoding: str, colorspace: str) -> None:
    """Write ``array`` with the writer of ``encoding`` (``"png8"``, ``"png16"`` or
    ``"exr"``, see :data:`ENCODINGS`)."""
    if encoding not in _WRITERS:
        raise ValueError(f"encoding: expected one of {', '.join(ENCODINGS)}, got {encoding!r}")
    _WRITERS[encoding](path, array, colorspace)


def stored_values(array, encoding: str) -> np.ndarray:
    """(H, W, C) float32: what :func:`read_image` returns for ``array`` written with
    ``encoding`` — bit for bit, without writing.

    Integer images are quantised as the writers do and decoded as OpenImageIO does
    (``v · float32(1 / max)``, measured: not ``v / max``); EXR stores float32 exactly.
    Maps composed from other maps (the ORM's occlusion, a mask map's detail mask) use
    these values so that they match the shipped files texel for texel.
    """
    if encoding not in ENCODINGS:
        raise ValueError(f"encoding: expected one of {', '.join(ENCODINGS)}, got {encoding!r}")
    maximum = ENCODINGS[encoding][1]
    a = _as_hwc(array)
    if maximum is None:
        return a.astype(np.float32)
    q = _integer_pixels(a, maximum, np.uint8 if maximum == 255 else np.uint16)
    return q.astype(np.float32) * np.float32(1.0 / maximum)


# --------------------------------------------------------------------------- readers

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


def decode_image(data: bytes, hint: str = "") -> np.ndarray:
    """Decode an encoded image (PNG, JPEG, … bytes, e.g. embedded in a GLB) into (H, W, C)
    float32 as :func:`read_image` does.

    OpenImageIO's Python API reads files, so the bytes go through a temporary file whose
    suffix comes from the bytes' signature (else from ``hint``, a name for messages).
    Raises OSError naming ``hint`` when the bytes cannot be decoded.
    """
    ext = ".jpg" if data[:3] == b"\xff\xd8\xff" else ".png" if data[:8] == b"\x89PNG\r\n\x1a\n" \
        else (Path(hint).suffix or ".img")
    fd, name = tempfile.mkstemp(suffix=ext, prefix="crackbake_image_")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        try:
            return read_image(name)[0]
        except OSError as exc:
            raise OSError(f"cannot decode the image {hint or '(bytes)'}: {exc}") from exc
    finally:
        os.unlink(name)


def read_grayscale(path) -> np.ndarray:
    """(H, W) float32 intensity in [0, 1] of an image file: the mean of its colour
    channels, alpha ignored.  Raises ValueError naming the file when it cannot be read."""
    try:
        px = read_image(path)[0]
    except OSError as exc:
        raise ValueError(f"{path}: cannot read the image: {exc}") from None
    if px.size == 0:
        raise ValueError(f"{path}: the image has no pixels")
    ch = px.shape[2]
    colour = px[:, :, : 3 if ch >= 3 else 1]
    return np.clip(colour.mean(axis=2), 0.0, 1.0)
