"""The baked maps: what each one is (:data:`MAPS`), the raster channels they are made
from (:data:`CHANNELS`), and :func:`finish_maps`, which turns the padded raster into
:class:`BakedMap` arrays — in memory; writing files is the formats' job.

=============  ========  =====================================================  ==========
map            channels  content                                                stored as
=============  ========  =====================================================  ==========
crack_mask     1         crack coverage 0–1 (walls, or anti-aliased lines)      png8
normal         3         tangent-space normal, OpenGL (+Y) or DirectX (−Y);      png8
                         texel t = (n + 1) / 2, renormalised per texel
ao             1         ambient occlusion from crack depth (1 = open)          png8
crack_age      1         normalised birth time of the crack (0–1) on crack      png16
                         texels, 0 elsewhere
cell_id        1         one value in [0, 1) per crack-bounded cell             png16
depth          1         crack depth below the surface, mesh units              png16/exr
curl           1         curl lift of crack rims, mesh units                    png16/exr
height         1         curl − depth + detail of S over L, mesh units          png16/exr
=============  ========  =====================================================  ==========

Every map is a data map (linear, no sRGB tag; docs/conventions.md, "colour spaces").  A
``png16`` depth, curl or height map is normalised to [0, 1] and carries its ``range``
(value = lo + texel · (hi − lo), mesh units); ``exr`` stores mesh units as they are.

A new map: add a :class:`MapSpec` to :data:`MAPS`, compute its texels in
:func:`finish_maps` (from the raster channels; a new per-corner quantity needs a channel
here and its value in :mod:`baker.pipeline.assembly`), and ship it from
:func:`baker.package.gather.gather` (material slot or data map, named by the profiles).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.ndimage import gaussian_filter

from .settings import BakeSettings

#: Attribute channels of the rasterised buffer, in order.
CHANNELS = ("mask", "depth", "nx", "ny", "nz", "curl", "detail", "age", "cell")
CH_MASK, CH_DEPTH, CH_NX, CH_NY, CH_NZ, CH_CURL, CH_DETAIL, CH_AGE, CH_CELL = range(9)
#: Below this crack coverage a texel is not a crack texel (its age map value is 0): one
#: sample of 16 at 4× supersampling is 0.0625, quantisation noise of the mask is far less.
AGE_MIN_COVERAGE = 1e-3
N_CHANNELS = len(CHANNELS)


@dataclass(frozen=True)
class MapSpec:
    """What a map holds: ``channels``, ``unit`` of its values, the ``encoding`` of its
    file (``"png8"``, ``"png16"``, or ``"data"``: png16 normalised or exr by
    ``BakeSettings.data_format``), its ``role`` in the manifest and a one-line
    ``description``."""

    name: str
    channels: int
    unit: str
    encoding: str
    role: str
    description: str


MAPS: dict[str, MapSpec] = {s.name: s for s in (
    MapSpec("crack_mask", 1, "coverage", "png8", "crack mask", "crack coverage 0–1"),
    MapSpec("normal", 3, "unit vector", "png8", "normal",
            "tangent-space normal, texel = (n + 1) / 2"),
    MapSpec("ao", 1, "occlusion", "png8", "occlusion", "ambient occlusion from crack depth"),
    MapSpec("crack_age", 1, "normalised time", "png16", "crack age",
            "normalised birth time of the crack on crack texels, 0 elsewhere"),
    MapSpec("cell_id", 1, "cell value", "png16", "cell id", "one value in [0, 1) per cell"),
    MapSpec("depth", 1, "mesh units", "data", "crack depth", "crack depth below the surface"),
    MapSpec("curl", 1, "mesh units", "data", "curl height", "curl lift of crack rims"),
    MapSpec("height", 1, "mesh units", "data", "height", "curl − depth + detail over L"),
)}
#: The colour space every baked map is written in (PNG: no colour chunk; EXR: linear).
MAP_COLORSPACE = "linear"


@dataclass(frozen=True)
class BakedMap:
    """One baked map in memory.

    Attributes
    ----------
    spec : MapSpec — what it is.
    texels : (R, R, C) float32 — exactly the values its file stores: in [0, 1] for PNG
        encodings, mesh units for EXR.
    encoding : "png8", "png16" or "exr".
    range : (lo, hi) or None — value = lo + texel · (hi − lo); None when the texels are
        the values (EXR).
    colorspace : the image writers' colour space (:data:`MAP_COLORSPACE`).
    """

    spec: MapSpec
    texels: np.ndarray
    encoding: str
    range: tuple[float, float] | None
    colorspace: str = MAP_COLORSPACE

    @property
    def name(self) -> str:
        return self.spec.name

    def values(self) -> np.ndarray:
        """(R, R, C) float64 values in the map's unit (range applied)."""
        t = self.texels.astype(np.float64)
        if self.range is None:
            return t
        lo, hi = self.range
        return lo + t * (hi - lo)


def finish_maps(vals: np.ndarray, settings: BakeSettings, h: float, *,
                wrap: bool = False, charts: np.ndarray | None = None,
                covered: np.ndarray | None = None) -> dict[str, BakedMap]:
    """Every map of :data:`MAPS` from the padded raster ``vals`` (H, W, N_CHANNELS).

    ``wrap``: the maps are of a periodic tile, so the AO blur wraps around the borders
    (``mode="wrap"``) instead of reflecting at them.  ``charts`` (H, W): the UV chart of
    each texel (−1: none, :mod:`baker.pipeline.charts`); the AO blur of a chart's texels
    then averages only that chart's covered texels (``covered`` (H, W) bool; default
    every texel of the chart; :func:`chart_blur`), so one chart's cracks do not darken a
    neighbour packed closer than the blur's reach.

    ``h`` is S's mean edge length (mesh units): the AO saturates at the wall depth
    ``wall_depth · h``.  AO darkens texels by crack coverage, half at the rim and fully at
    the bottom, blurred by ``ao_radius_px`` (at 2048², scaled), then scaled by
    ``ao_strength``.
    """
    mask = np.clip(vals[..., CH_MASK], 0.0, 1.0)
    n = vals[..., CH_NX:CH_NZ + 1]
    n = n / np.maximum(np.linalg.norm(n, axis=-1, keepdims=True), 1e-12)
    depth = np.maximum(vals[..., CH_DEPTH], 0.0)
    curl = np.maximum(vals[..., CH_CURL], 0.0)
    height = curl - depth + vals[..., CH_DETAIL]
    dmax = max(settings.wall_depth * h, 1e-12)
    occ = mask * (0.5 + 0.5 * np.clip(depth / dmax, 0, 1))
    if settings.ao_radius_px > 0:
        sigma = settings.ao_radius_px * settings.resolution / 2048
        blurred = gaussian_filter(occ, sigma, mode="wrap" if wrap else "reflect")
        if charts is not None:
            blurred = chart_blur(occ, charts, sigma, blurred, covered)
        occ = np.maximum(occ, blurred)
    ao = 1.0 - settings.ao_strength * np.clip(occ, 0.0, 1.0)

    # the age channel is the crack's age × crack coverage (the surface carries 0): divided
    # by the coverage, a texel holds its crack's age, also at a crack's anti-aliased edge
    age = np.where(mask > AGE_MIN_COVERAGE, vals[..., CH_AGE] / np.maximum(mask, 1e-12), 0.0)
    texels = {"crack_mask": mask[..., None], "normal": np.clip(0.5 * n + 0.5, 0, 1),
              "ao": ao[..., None], "crack_age": np.clip(age, 0, 1),
              "cell_id": np.clip(vals[..., CH_CELL], 0, 1)}
    out = {k: BakedMap(MAPS[k], _hwc(t), MAPS[k].encoding,
                       (-1.0, 1.0) if k == "normal" else (0.0, 1.0))
           for k, t in texels.items()}
    for key, arr in (("depth", depth), ("curl", curl), ("height", height)):
        if settings.data_format == "exr":
            out[key] = BakedMap(MAPS[key], _hwc(arr.astype(np.float32)), "exr", None)
        else:
            lo, hi = float(arr.min()), float(arr.max())
            norm = (arr - lo) / (hi - lo) if hi > lo else np.zeros_like(arr)
            out[key] = BakedMap(MAPS[key], _hwc(norm), "png16", (lo, hi))
    return out


def chart_blur(a: np.ndarray, charts: np.ndarray, sigma: float,
               out: np.ndarray | None = None, covered: np.ndarray | None = None) -> np.ndarray:
    """(H, W) Gaussian blur of ``a`` within each chart: a texel of chart c takes the
    normalised blur of c's ``covered`` texels only, Σ G·a·w / Σ G·w with w = [c] ∧ covered
    (normalised convolution; the padding, copies of the border, would weigh the border
    by how much padding a packing left), computed in c's bounding box grown by the
    kernel's reach; texels of no chart (−1), and padding out of the kernel's reach of
    its chart, keep ``out``'s value (default: ``a``'s)."""
    res = np.array(a if out is None else out, np.float64, copy=True)
    reach = int(np.ceil(4.0 * sigma)) + 1          # gaussian_filter's truncate = 4
    ids = np.unique(charts[charts >= 0])
    if ids.size == 0:
        return res.astype(a.dtype)
    # bounding boxes of every chart in one pass
    ys, xs = np.nonzero(charts >= 0)
    c = charts[ys, xs]
    r0 = np.full(ids.max() + 1, np.iinfo(np.int64).max)
    c0 = r0.copy()
    r1 = np.full(ids.max() + 1, -1)
    c1 = r1.copy()
    np.minimum.at(r0, c, ys)
    np.minimum.at(c0, c, xs)
    np.maximum.at(r1, c, ys)
    np.maximum.at(c1, c, xs)
    H, W = a.shape
    for k in ids:
        y0, y1 = max(r0[k] - reach, 0), min(r1[k] + reach + 1, H)
        x0, x1 = max(c0[k] - reach, 0), min(c1[k] + reach + 1, W)
        mine = charts[y0:y1, x0:x1] == k
        w = mine if covered is None else mine & covered[y0:y1, x0:x1]
        num = gaussian_filter(np.where(w, a[y0:y1, x0:x1], 0.0), sigma, mode="constant")
        den = gaussian_filter(w.astype(np.float64), sigma, mode="constant")
        put = mine & (den > 1e-9)
        sub = res[y0:y1, x0:x1]
        sub[put] = num[put] / den[put]
    return res.astype(a.dtype)


def _hwc(a: np.ndarray) -> np.ndarray:
    a = np.asarray(a, np.float32)
    return a[..., None] if a.ndim == 2 else a
