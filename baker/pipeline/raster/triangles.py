"""Triangles in UV space: :func:`rasterize` (see :mod:`baker.pipeline.raster` for the
conventions and the approach)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import context
from .glsl import draw_source, face_vectors, layout, reduce_source

#: Largest supersampled tile edge in samples: 2048² RGBA32F is 64 MiB per attachment.
DEFAULT_TILE_SAMPLES = 2048
#: Largest number of attribute channels (four RGBA32F attachments, plus one for coverage).
MAX_CHANNELS = 16
#: Largest supported supersampling factor per axis (64 samples per texel).
MAX_SUPERSAMPLE = 8
#: Sub-pixel bits we snap to at most; llvmpipe and most GPUs rasterise with 8.
MAX_SNAP_BITS = 8
#: Extra outward offset of conservative edges, in samples: a sample exactly on the
#: expanded edge would otherwise be dropped by the fill rule.
CONSERVATIVE_EPS = 1.0 / 64.0


@dataclass(frozen=True)
class Raster:
    """Result of :func:`rasterize`.

    Attributes
    ----------
    values : numpy.ndarray
        (H, W, C) float32: per texel, the mean of the attribute over the covered samples
        (coverage-weighted average; no background enters it).  0 where ``coverage == 0``.
    coverage : numpy.ndarray
        (H, W) float32 in [0, 1]: the fraction of the texel's ``s × s`` samples covered
        (with ``owner``: covered by the texel's owner).
    owner : numpy.ndarray or None
        (H, W) int64: the owner id of each texel (−1: none), when :func:`rasterize` was
        given per-face owners; else None.
    """

    values: np.ndarray
    coverage: np.ndarray
    owner: np.ndarray | None = None


# --------------------------------------------------------------------------- validation

def resolution_hw(resolution) -> tuple[int, int]:
    """(H, W) from an int (square) or an (H, W) pair."""
    if isinstance(resolution, (int, np.integer)):
        h = w = int(resolution)
    else:
        try:
            h, w = (int(r) for r in resolution)
        except (TypeError, ValueError):
            raise ValueError(f"resolution: expected an int or an (H, W) pair, got {resolution!r}")
    if h < 1 or w < 1:
        raise ValueError(f"resolution: expected positive sizes, got {(h, w)}")
    return h, w


def check_uv(uv) -> np.ndarray:
    uv = np.asarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"uv: expected a (K, 2) float array, got shape {uv.shape}")
    if not np.all(np.isfinite(uv)):
        raise ValueError("uv: expected finite coordinates, found NaN or inf")
    return uv


def check_index(idx, n_vertices: int, width: int, name: str) -> np.ndarray:
    arr = np.asarray(idx)
    if arr.size == 0:
        arr = arr.reshape(0, width)
    if arr.ndim != 2 or arr.shape[1] != width or not (
            np.issubdtype(arr.dtype, np.integer) or arr.size == 0):
        raise ValueError(f"{name}: expected an (M, {width}) int array, got shape {arr.shape} "
                         f"dtype {arr.dtype}")
    arr = arr.astype(np.int64)
    if arr.size and (arr.min() < 0 or arr.max() >= n_vertices):
        raise ValueError(f"{name}: expected vertex indices in [0, {n_vertices}), "
                         f"got [{arr.min()}, {arr.max()}]")
    return arr


def check_supersample(supersample) -> int:
    if not isinstance(supersample, (int, np.integer)) or not 1 <= supersample <= MAX_SUPERSAMPLE:
        raise ValueError(f"supersample: expected an int in [1, {MAX_SUPERSAMPLE}], "
                         f"got {supersample!r}")
    return int(supersample)


# --------------------------------------------------------------------------- geometry

def _snap_bits(ctx) -> int:
    try:
        bits = int(ctx.info.get("GL_SUBPIXEL_BITS", MAX_SNAP_BITS))
    except (TypeError, ValueError):  # pragma: no cover - driver dependent
        bits = MAX_SNAP_BITS
    return max(1, min(bits, MAX_SNAP_BITS))


def _conservative_corners(p: np.ndarray) -> np.ndarray:
    """Grow triangles for conservative rasterisation (Hasselgren et al. 2005).

    Every edge of ``p`` (M, 3, 2), in samples, moves outward by the support of a one-sample
    square, ½(|n_x| + |n_y|) (+ ``CONSERVATIVE_EPS``), so every sample whose pixel square
    touches the triangle lies inside the result (M, 3, 2).  ``p`` must be non-degenerate.
    """
    area2 = ((p[:, 1, 0] - p[:, 0, 0]) * (p[:, 2, 1] - p[:, 0, 1])
             - (p[:, 1, 1] - p[:, 0, 1]) * (p[:, 2, 0] - p[:, 0, 0]))
    sign = np.sign(area2)[:, None]
    e = np.roll(p, -1, axis=1) - p                       # edge i: p_i → p_{i+1}
    n = np.stack([e[..., 1], -e[..., 0]], axis=-1) * sign[:, :, None]  # outward for either winding
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    c = np.einsum("mij,mij->mi", n, p) + 0.5 * np.abs(n).sum(axis=-1) + CONSERVATIVE_EPS
    # corner i lies on the lines of edges i-1 and i: solve [n_{i-1}; n_i] x = [c_{i-1}; c_i]
    n0, c0 = np.roll(n, 1, axis=1), np.roll(c, 1, axis=1)
    det = n0[..., 0] * n[..., 1] - n0[..., 1] * n[..., 0]
    x = (c0 * n[..., 1] - c * n0[..., 1]) / det
    y = (n0[..., 0] * c - n[..., 0] * c0) / det
    return np.stack([x, y], axis=-1)


def _face_data(uv, attributes, faces, size_samples, snap, conservative, owner=None):
    """Vertex buffer data (3 F, floats) for the non-degenerate faces and their sample bboxes.

    Returns (data float32 (F, 3, n), lo (F, 2), hi (F, 2)) where lo/hi bound the drawn
    triangle in global sample units.  ``owner`` (M,): a per-face value appended as the
    last channel (constant over the face, so every sample carries it exactly).
    """
    channels = attributes.shape[1] + (owner is not None)
    groups = (channels + 3) // 4
    p = uv[faces] * np.asarray(size_samples, np.float64)          # (M, 3, 2) samples
    p = np.round(p * snap) / snap
    d1, d2 = p[:, 1] - p[:, 0], p[:, 2] - p[:, 0]
    det = d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]
    keep = det != 0.0                                             # zero area covers no sample
    p, d1, d2, det = p[keep], d1[keep], d2[keep], det[keep]
    f = faces[keep]
    m = f.shape[0]
    # b = Minv (x - p0) with M = [d1 d2] (columns): Minv = [[d2y, -d2x], [-d1y, d1x]] / det
    minv = np.stack([d2[:, 1], -d2[:, 0], -d1[:, 1], d1[:, 0]], axis=1) / det[:, None]
    if conservative:
        drawn = np.round(_conservative_corners(p) * snap) / snap
        box = np.concatenate([p.min(axis=1) - 0.5, p.max(axis=1) + 0.5], axis=1)
    else:
        drawn = p
    a = attributes.astype(np.float64)[f]                          # (M, 3, C)
    if owner is not None:
        a = np.concatenate([a, np.repeat(owner[keep][:, None, None], 3, axis=1)], axis=2)

    def grouped(vals):  # (M, C) → (M, groups, 4), zero-padded
        out = np.zeros((m, 4 * groups), np.float64)
        out[:, :channels] = vals
        return out.reshape(m, groups, 4)

    # per group g: a_g (corner 0), d_g = a1 − a0, e_g = a2 − a0
    per_group = np.stack([grouped(a[:, 0]), grouped(a[:, 1] - a[:, 0]),
                          grouped(a[:, 2] - a[:, 0])], axis=2).reshape(m, 1, 12 * groups)
    cols = [drawn, np.broadcast_to(p[:, None, 0], (m, 3, 2)),
            np.broadcast_to(minv[:, None], (m, 3, 4))]
    if conservative:
        cols.append(np.broadcast_to(box[:, None], (m, 3, 4)))
    cols.append(np.broadcast_to(per_group, (m, 3, 12 * groups)))
    data = np.concatenate(cols, axis=2).astype(np.float32)
    return data, drawn.min(axis=1), drawn.max(axis=1)


def _attribute_names(channels: int, conservative: bool) -> list[str]:
    groups = (channels + 3) // 4
    return ["in_pos", "in_minv"] + [f"in_{x}" for x in face_vectors(groups, conservative)]


# --------------------------------------------------------------------------- rasterize

#: Owner ids travel as float32 samples: exact below 2**24.
MAX_OWNER = 1 << 24


def rasterize(uv, attributes, faces, resolution, *, supersample: int = 1,
              conservative: bool = False, tile_size: int | None = None,
              owner=None, prior=None) -> Raster:
    """Draw triangles at their UV positions and average per-vertex attributes per texel.

    Parameters
    ----------
    uv : array_like
        (K, 2) float texture coordinates, [0, 1]² spans the image, (0, 0) is its top-left
        corner (glTF: image row 0 is ``v = 0``).  Parts outside [0, 1]² are clipped.
    attributes : array_like
        (K, C) float32 per-vertex values, 1 ≤ C ≤ 16 (``MAX_CHANNELS``), interpolated
        linearly in UV.  For per-face (flat) values duplicate the vertices so that each
        face has its own three (see the module notes).
    faces : array_like
        (M, 3) int vertex indices.  Faces whose snapped UV area is zero cover no sample
        and are skipped.  Where faces overlap, the later one wins per sample.
    resolution : int or (int, int)
        Output size: an int for a square image or ``(H, W)`` in texels.
    supersample : int, optional
        Samples per texel edge ``s`` (1 ≤ s ≤ 8): the image is drawn at ``(H s, W s)`` and
        box-filtered back.  2 or 4 anti-alias the island edges.
    conservative : bool, optional
        If True every sample whose one-sample pixel square touches a face counts as
        covered (each face is grown by half a sample, clipped to its half-sample-grown
        bounding box; values there are taken at the nearest point of the face).  Every
        texel a face touches then has ``coverage > 0``, which keeps sub-texel islands and
        slivers in the map.
    tile_size : int, optional
        Edge of a rendering tile in output texels.  Default: ``2048 // s`` (2048² samples
        per tile).  Results do not depend on it.
    owner : array_like, optional
        (M,) int in [0, 2²⁴): an owner id per face (a UV chart).  Every texel then gets
        one owner — ``prior``'s where that is ≥ 0, else the id of most of its covered
        samples (ties: the smaller id) — and averages only its owner's samples, so no
        texel mixes two owners' values; ``coverage`` is the owner's covered fraction and
        :attr:`Raster.owner` the owner map.
    prior : array_like, optional
        (H, W) int owner decided beforehand (e.g. by the charts' own triangles), −1
        where the samples decide; only with ``owner``.

    Returns
    -------
    Raster
        ``values`` (H, W, C) float32, the coverage-weighted mean of the covered samples
        (0 where nothing is covered); ``coverage`` (H, W) float32 in [0, 1], the covered
        fraction of the ``s²`` samples.

    Raises
    ------
    ValueError
        For malformed inputs (shapes, non-finite values, indices out of range).
    EGLUnavailable
        When no EGL context can be created.

    Notes
    -----
    Deterministic: the same inputs give identical arrays (and identical arrays for any
    ``tile_size``).  Samples follow the GL's top-left fill rule, so two faces sharing an
    edge cover each of its samples exactly once.
    """
    uv = check_uv(uv)
    attributes = np.asarray(attributes)
    if attributes.ndim != 2 or attributes.shape[0] != uv.shape[0]:
        raise ValueError(f"attributes: expected a (K, C) array with K = {uv.shape[0]} "
                         f"(one row per uv), got shape {attributes.shape}")
    channels = attributes.shape[1]
    if not 1 <= channels <= MAX_CHANNELS:
        raise ValueError(f"attributes: expected 1 to {MAX_CHANNELS} channels, got {channels}")
    attributes = attributes.astype(np.float32)
    if not np.all(np.isfinite(attributes)):
        raise ValueError("attributes: expected finite values, found NaN or inf")
    faces = check_index(faces, uv.shape[0], 3, "faces")
    h, w = resolution_hw(resolution)
    owner, prior = _check_owner(owner, prior, faces.shape[0], (h, w))
    if owner is not None:
        if channels + 1 > MAX_CHANNELS:
            raise ValueError(f"attributes: expected at most {MAX_CHANNELS - 1} channels with "
                             f"owner, got {channels}")
        channels += 1
    ss = check_supersample(supersample)
    if tile_size is None:
        tile = max(1, DEFAULT_TILE_SAMPLES // ss)
    elif isinstance(tile_size, (int, np.integer)) and tile_size >= 1:
        tile = int(tile_size)
    else:
        raise ValueError(f"tile_size: expected a positive int, got {tile_size!r}")

    ctx = context.gl_context()
    limit = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
    if tile * ss > limit:
        tile = limit // ss
    values = np.zeros((h, w, channels), np.float32)
    coverage = np.zeros((h, w), np.float32)
    if owner is not None:
        values[..., -1] = prior  # tiles no face reaches keep their prior owner

    def result():
        if owner is None:
            return Raster(values, coverage)
        return Raster(np.ascontiguousarray(values[..., :-1]), coverage,
                      values[..., -1].astype(np.int64))

    if faces.shape[0] == 0:
        return result()

    snap = float(2 ** _snap_bits(ctx))
    data, lo, hi = _face_data(uv, attributes, faces, (w * ss, h * ss), snap, conservative,
                              owner)
    if data.shape[0] == 0:
        return result()
    _render_tiles(ctx, data, lo, hi, channels, conservative, (h, w), ss, tile, values, coverage,
                  prior)
    return result()


def _check_owner(owner, prior, n_faces: int, hw: tuple[int, int]):
    """(owner (M,) float64 or None, prior (H, W) float32 or None), validated."""
    if owner is None:
        if prior is not None:
            raise ValueError("prior: expected only together with owner")
        return None, None
    arr = np.asarray(owner)
    if arr.shape != (n_faces,) or not (np.issubdtype(arr.dtype, np.integer) or arr.size == 0):
        raise ValueError(f"owner: expected an ({n_faces},) int array (one id per face), got "
                         f"shape {arr.shape} dtype {arr.dtype}")
    if arr.size and (arr.min() < 0 or arr.max() >= MAX_OWNER):
        raise ValueError(f"owner: expected ids in [0, {MAX_OWNER}), got "
                         f"[{arr.min()}, {arr.max()}]")
    if prior is None:
        pri = np.full(hw, -1.0, np.float32)
    else:
        pri = np.asarray(prior)
        if pri.shape != hw or not np.issubdtype(pri.dtype, np.integer):
            raise ValueError(f"prior: expected an {hw} int array, got shape {pri.shape} "
                             f"dtype {pri.dtype}")
        if pri.size and (pri.min() < -1 or pri.max() >= MAX_OWNER):
            raise ValueError(f"prior: expected ids in [-1, {MAX_OWNER}), got "
                             f"[{pri.min()}, {pri.max()}]")
        pri = pri.astype(np.float32)
    return arr.astype(np.float64), pri


def _render_tiles(ctx, data, lo, hi, channels, conservative, hw, ss, tile, values, coverage,
                  prior=None):
    import moderngl

    h, w = hw
    comps = layout(channels)
    th, tw = min(tile, h), min(tile, w)            # texels per tile
    sh, sw = th * ss, tw * ss                      # samples per tile
    # The viewport spans the whole supersampled image, whatever tile the framebuffer holds
    # (it is offset by minus the tile's origin; the GL discards what falls outside the
    # framebuffer).  Every tile then sees identical clip coordinates, so the GL's clipping
    # (llvmpipe clips at the viewport: a viewport the size of the tile made edge samples of
    # tile-crossing faces flip between tilings) cuts the same triangles the same way, and a
    # power-of-two size makes the NDC ↔ window transform exact: the snapped corners reach
    # the rasteriser unchanged.  Images larger than the GL's largest viewport (16384² on
    # llvmpipe) get the largest viewport centred on each tile instead; there only faces
    # that cross its border (UVs far outside [0, 1]) can differ between tilings.
    vp_max = int(min(ctx.info["GL_MAX_VIEWPORT_DIMS"]))
    vp_max = 1 << (vp_max.bit_length() - 1)
    vp = 1 << (max(w * ss, h * ss) - 1).bit_length()
    whole = vp <= vp_max
    if not whole:
        vp = vp_max
    step = tile * ss
    # tiles each face's drawn bounding box touches (one sample of margin)
    tx0 = np.clip(np.floor((lo[:, 0] - 1.0) / step), 0, None).astype(np.int64)
    ty0 = np.clip(np.floor((lo[:, 1] - 1.0) / step), 0, None).astype(np.int64)
    tx1 = np.floor((hi[:, 0] + 1.0) / step).astype(np.int64)
    ty1 = np.floor((hi[:, 1] + 1.0) / step).astype(np.int64)

    owned = prior is not None
    draw = context.program(("draw", channels, bool(conservative), ss if owned else 0),
                           lambda: draw_source(channels, bool(conservative),
                                               ss if owned else 0))
    reduce_ = context.program(("reduce", channels, ss, owned),
                              lambda: reduce_source(channels, ss, owned))
    names = _attribute_names(channels, conservative)
    fmt = " ".join(["4f"] * len(names))
    released = []
    try:
        vbo = ctx.buffer(np.ascontiguousarray(data).tobytes())
        released.append(vbo)
        big, small = [], []
        for k in comps:
            for size, group in (((sw, sh), big), ((tw, th), small)):
                tex = ctx.texture(size, k, dtype="f4")
                released.append(tex)
                tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
                group.append(tex)
        depth = None
        if owned:
            depth = ctx.depth_texture((sw, sh))
            released.append(depth)
        fbo_big = ctx.framebuffer(color_attachments=big, depth_attachment=depth)
        fbo_small = ctx.framebuffer(color_attachments=small)
        released += [fbo_big, fbo_small]
        empty_vao = ctx.vertex_array(reduce_, [])
        released.append(empty_vao)
        for j in range(len(comps)):
            reduce_[f"src{j}"].value = j
        if owned:
            prior_tex = ctx.texture((tw, th), 1, dtype="f4")
            released.append(prior_tex)
            prior_tex.filter = (moderngl.NEAREST, moderngl.NEAREST)
            reduce_["prior"].value = len(comps)
            draw["prior"].value = len(comps)
        draw["scale"].value = (2.0 / vp, 2.0 / vp)
        if whole:
            draw["vp_origin"].value = (0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)
        if owned:
            ctx.depth_func = "<="   # equal depth: the later face wins, as without owners

        corner = np.arange(3, dtype=np.uint32)
        for ty in range((h + tile - 1) // tile):
            for tx in range((w + tile - 1) // tile):
                sel = np.flatnonzero((tx0 <= tx) & (tx <= tx1) & (ty0 <= ty) & (ty <= ty1))
                if sel.size == 0:
                    continue
                idx = (sel.astype(np.uint32)[:, None] * 3 + corner).ravel()
                r0, c0 = ty * tile, tx * tile
                rh, rw = min(th, h - r0), min(tw, w - c0)
                if owned:  # this tile's prior owners (GL row 0 = image row 0)
                    block = np.full((th, tw), -1.0, np.float32)
                    block[:rh, :rw] = prior[r0:r0 + rh, c0:c0 + rw]
                    prior_tex.write(block.tobytes())
                    prior_tex.use(location=len(comps))
                ibo = ctx.buffer(idx.tobytes())
                vao = ctx.vertex_array(draw, [(vbo, fmt, *names)], index_buffer=ibo,
                                       index_element_size=4)
                try:
                    x0, y0 = tx * step, ty * step
                    if whole:
                        ox, oy = 0, 0
                    else:
                        ox, oy = x0 + (sw - vp) // 2, y0 + (sh - vp) // 2
                        draw["vp_origin"].value = (float(ox), float(oy))
                    fbo_big.use()
                    fbo_big.clear(0.0, 0.0, 0.0, 0.0, depth=1.0)
                    fbo_big.viewport = (ox - x0, oy - y0, vp, vp)
                    draw["tile_origin"].value = (float(x0), float(y0))
                    if owned:
                        ctx.enable(moderngl.DEPTH_TEST)
                    vao.render(moderngl.TRIANGLES)
                finally:
                    ctx.disable(moderngl.DEPTH_TEST)
                    vao.release()
                    ibo.release()
                fbo_small.use()
                fbo_small.viewport = (0, 0, tw, th)
                for j, t in enumerate(big):
                    t.use(location=j)
                if owned:
                    prior_tex.use(location=len(comps))
                empty_vao.render(moderngl.TRIANGLES, vertices=3)
                _read_tile(fbo_small, comps, channels, rw, rh,
                           values[r0:r0 + rh, c0:c0 + rw], coverage[r0:r0 + rh, c0:c0 + rw])
    finally:
        ctx.depth_func = "<"
        for obj in reversed(released):
            obj.release()


def _read_tile(fbo, comps, channels, rw, rh, values_out, coverage_out):
    """Copy the reduced tile (GL row 0 = image row 0, since v grows with GL's y) out."""
    c = 0
    for j, k in enumerate(comps):
        raw = fbo.read(viewport=(0, 0, rw, rh), components=k, attachment=j, dtype="f4")
        block = np.frombuffer(raw, np.float32).reshape(rh, rw, k)
        for i in range(k):
            if c + i < channels:
                values_out[:, :, c + i] = block[:, :, i]
            elif c + i == channels:
                coverage_out[:, :] = block[:, :, i]
        c += k
