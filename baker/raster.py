"""Triangle and line rasterisation in UV space with moderngl over EGL (the baker's GPU adapter).

Motivation.  Every baked map (normal, ORM, depth, crack masks) is a per-texel average of a
quantity defined on the triangles of a UV atlas.  :func:`rasterize` draws triangles at their
UV positions into float32 render targets, supersampled and box-filtered, and returns the
coverage-weighted average of the covered samples together with the covered fraction.

Conventions.

* ``uv`` (0, 0) is the **top-left** corner of the image and image row 0 is ``v = 0`` (glTF);
  texel ``(row i, column j)`` has its centre at ``uv = ((j + 0.5) / W, (i + 0.5) / H)``.
* Sample ``(r, c)`` of the supersampled image (``s`` samples per texel edge) sits at
  ``((c + 0.5) / (W s), (r + 0.5) / (H s))``: the samples of a texel form a regular
  ``s × s`` grid whose mean is the texel centre.
* Attributes are interpolated *linearly in UV* (an orthographic drawing: no perspective
  division).  The interpolation is not left to the GL's varyings: each face carries its
  corner values as flat data and the fragment shader evaluates
  ``a0 + (a1 − a0) b1 + (a2 − a0) b2`` from barycentrics of the sample's *global* position.
  That makes a constant attribute reproduce exactly and makes results independent of the
  tiling (the same floating-point operations on the same numbers in every tile).
* Per-face (flat) attributes: give every face its own three vertices (duplicate the shared
  ones, e.g. ``uv[faces].reshape(-1, 2)``, ``np.repeat(face_values, 3, axis=0)``,
  ``faces = np.arange(3 M).reshape(M, 3)``).
* Where faces overlap in UV the later face (higher index) wins at each sample.

Approach.  Corner positions are converted to supersampled pixel units in float64 and snapped
to the GL's sub-pixel grid (1/256 pixel on llvmpipe); attribute data are computed per face
in float64 and sent as float32.  The supersampled image is drawn in tiles (at most
``DEFAULT_TILE_SAMPLES`` samples on a side, e.g. 2048² samples = 512² texels at 4×), each
face only into the tiles its bounding box touches, through one power-of-two viewport that
spans the whole image and is shifted per tile: every tile sees the same clip coordinates
and an exact NDC → window transform, so the rasteriser gets the same fixed-point corners
(and clips the same way) whatever the tiling.  A second pass on the GPU reduces every
``s × s`` block to one texel, so only final-resolution data is read back.  Channels are
packed four to an RGBA32F colour attachment (up to 16 attribute channels + 1 coverage
channel = 5 attachments).  About 1.5 s for 100k triangles, 4 channels, 2048² at 4× on
two llvmpipe cores (``tools/bench_raster.py``).

Alternatives.  MSAA offers at most 4 samples on llvmpipe, on a rotated pattern, and its
resolve would need the same coverage normalisation; rasterising barycentrics + face ids and
interpolating on the CPU needs the full supersampled image in host memory (1 GiB per
channel group at 2048², 4×).  The GL's own interpolation of varyings is set up per
framebuffer and promises no tile independence, which is why it is not used.

Testing: ``tests/test_raster.py`` (analytic areas, exact constants, linear ramps, the row
orientation, anti-aliased edges, tile independence, the failure without EGL).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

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
#: Polygon used for round line caps (a 12-gon with the disc's area).
ROUND_CAP_SIDES = 12

_INSTALL_HINT = (
    "baker.raster needs an OpenGL 3.3 context through EGL. Install moderngl "
    "(pip install 'moderngl>=5.10,<6') and an EGL driver: on Debian/Ubuntu "
    "`apt-get install libegl1 libgl1-mesa-dri` gives Mesa's llvmpipe software renderer "
    "(no GPU needed); on a GPU machine install its driver with EGL support."
)


class EGLUnavailable(RuntimeError):
    """moderngl is missing or no headless (EGL) OpenGL 3.3 context can be created.

    The message says what to install.
    """


@dataclass(frozen=True)
class Raster:
    """Result of :func:`rasterize`.

    Attributes
    ----------
    values : numpy.ndarray
        (H, W, C) float32: per texel, the mean of the attribute over the covered samples
        (coverage-weighted average; no background enters it).  0 where ``coverage == 0``.
    coverage : numpy.ndarray
        (H, W) float32 in [0, 1]: the fraction of the texel's ``s × s`` samples covered.
    """

    values: np.ndarray
    coverage: np.ndarray


# --------------------------------------------------------------------------- context

_CONTEXT = None          # the process's moderngl context, created on first use
_PROGRAMS: dict = {}     # compiled programs of _CONTEXT, keyed by layout


def _create_context():
    try:
        import moderngl
    except ImportError as exc:  # pragma: no cover - depends on the installation
        raise EGLUnavailable(f"{_INSTALL_HINT} (moderngl cannot be imported: {exc})") from exc
    try:
        return moderngl.create_context(standalone=True, backend="egl", require=330)
    except Exception as exc:  # moderngl raises plain Exception subclasses from glcontext
        raise EGLUnavailable(f"{_INSTALL_HINT} (creating the EGL context failed: {exc})") from exc


def gl_context():
    """Return the process's standalone EGL moderngl context (created once, then cached).

    Returns
    -------
    moderngl.Context
        An OpenGL ≥ 3.3 core context without a window.

    Raises
    ------
    EGLUnavailable
        When moderngl is not installed or no EGL context can be created; the message says
        what to install.
    """
    global _CONTEXT
    if _CONTEXT is None:
        ctx = _create_context()
        _PROGRAMS.clear()
        _CONTEXT = ctx
    return _CONTEXT


def renderer_info() -> str:
    """Return the ``GL_RENDERER`` string of :func:`gl_context`.

    E.g. ``"llvmpipe (LLVM 15.0.6, 256 bits)"`` for Mesa's software renderer.
    """
    return str(gl_context().info["GL_RENDERER"])


# --------------------------------------------------------------------------- validation

def _resolution(resolution) -> tuple[int, int]:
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


def _check_uv(uv) -> np.ndarray:
    uv = np.asarray(uv, dtype=np.float64)
    if uv.ndim != 2 or uv.shape[1] != 2:
        raise ValueError(f"uv: expected a (K, 2) float array, got shape {uv.shape}")
    if not np.all(np.isfinite(uv)):
        raise ValueError("uv: expected finite coordinates, found NaN or inf")
    return uv


def _check_index(idx, n_vertices: int, width: int, name: str) -> np.ndarray:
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


def _check_supersample(supersample) -> int:
    if not isinstance(supersample, (int, np.integer)) or not 1 <= supersample <= MAX_SUPERSAMPLE:
        raise ValueError(f"supersample: expected an int in [1, {MAX_SUPERSAMPLE}], "
                         f"got {supersample!r}")
    return int(supersample)


# --------------------------------------------------------------------------- shaders

_XYZW = "xyzw"


def _layout(channels: int) -> list[int]:
    """Components of each colour attachment for ``channels`` values + 1 coverage channel.

    RGB32F is not required to be colour-renderable, so a 3-channel remainder uses RGBA.
    """
    total = channels + 1
    comps = [4] * (total // 4)
    rest = total % 4
    if rest:
        comps.append(4 if rest == 3 else rest)
    return comps


def _vec(k: int) -> str:
    return "float" if k == 1 else f"vec{k}"


def _draw_source(channels: int, conservative: bool) -> tuple[str, str]:
    groups = (channels + 3) // 4
    comps = _layout(channels)
    vs = ["#version 330 core",
          "in vec4 in_pos;      // xy: drawn corner, zw: origin corner p0 (global samples)",
          "in vec4 in_minv;     // inverse of [p1 - p0, p2 - p0], row-major",
          "uniform vec2 vp_origin; // viewport's lower-left corner in global samples",
          "uniform vec2 scale;     // 2 / viewport size in samples (a power of two)",
          "flat out vec2 v_origin;",
          "flat out vec4 v_minv;"]
    if conservative:
        vs += ["in vec4 in_box;", "flat out vec4 v_box;"]
    for g in range(groups):
        vs += [f"in vec4 in_a{g};", f"in vec4 in_d{g};", f"in vec4 in_e{g};",
               f"flat out vec4 v_a{g};", f"flat out vec4 v_d{g};", f"flat out vec4 v_e{g};"]
    vs += ["void main() {",
           "    gl_Position = vec4((in_pos.xy - vp_origin) * scale - 1.0, 0.0, 1.0);",
           "    v_origin = in_pos.zw;",
           "    v_minv = in_minv;"]
    if conservative:
        vs += ["    v_box = in_box;"]
    for g in range(groups):
        vs += [f"    v_a{g} = in_a{g};", f"    v_d{g} = in_d{g};", f"    v_e{g} = in_e{g};"]
    vs += ["}"]

    fs = ["#version 330 core",
          "uniform vec2 tile_origin; // the framebuffer's lower-left corner in global samples",
          "flat in vec2 v_origin;",
          "flat in vec4 v_minv;"]
    if conservative:
        fs += ["flat in vec4 v_box;"]
    for g in range(groups):
        fs += [f"flat in vec4 v_a{g};", f"flat in vec4 v_d{g};", f"flat in vec4 v_e{g};"]
    for j, k in enumerate(comps):
        fs += [f"layout(location = {j}) out {_vec(k)} out{j};"]
    fs += ["void main() {",
           "    vec2 p = gl_FragCoord.xy + tile_origin;  // exact: i + 0.5 plus an integer",
           "    vec2 d = p - v_origin;",
           "    vec2 b = vec2(dot(v_minv.xy, d), dot(v_minv.zw, d));"]
    if conservative:
        # Hasselgren et al. 2005 (GPU Gems 2, ch. 42): the expanded triangle is clipped to
        # the half-pixel-expanded bounding box; values are taken at the nearest point of
        # the original triangle (clamped barycentrics) instead of extrapolated.
        fs += ["    if (p.x < v_box.x || p.y < v_box.y || p.x > v_box.z || p.y > v_box.w) discard;",
               "    b = max(b, 0.0);",
               "    float sb = b.x + b.y;",
               "    if (sb > 1.0) b /= sb;"]
    for g in range(groups):
        fs += [f"    vec4 val{g} = v_a{g} + v_d{g} * b.x + v_e{g} * b.y;"]
    exprs = [f"val{c // 4}.{_XYZW[c % 4]}" for c in range(channels)] + ["1.0"]
    c = 0
    for j, k in enumerate(comps):
        parts = [exprs[c + i] if c + i < len(exprs) else "0.0" for i in range(k)]
        fs += [f"    out{j} = {_vec(k)}({', '.join(parts)});"]
        c += k
    fs += ["}"]
    return "\n".join(vs) + "\n", "\n".join(fs) + "\n"


def _reduce_source(channels: int, supersample: int) -> tuple[str, str]:
    comps = _layout(channels)
    n = len(comps)
    last, cov_comp = n - 1, channels - 4 * (n - 1)
    vs = ("#version 330 core\n"
          "void main() {  // one triangle covering the viewport\n"
          "    vec2 q = vec2(float((gl_VertexID << 1) & 2), float(gl_VertexID & 2));\n"
          "    gl_Position = vec4(q * 2.0 - 1.0, 0.0, 1.0);\n"
          "}\n")
    fs = ["#version 330 core",
          f"const int S = {supersample};"]
    for j, k in enumerate(comps):
        fs += [f"uniform sampler2D src{j};", f"layout(location = {j}) out {_vec(k)} dst{j};"]
    fs += ["void main() {",
           "    ivec2 base = ivec2(gl_FragCoord.xy) * S;",
           "    float n = 0.0;"]
    for j in range(n):
        fs += [f"    vec4 r{j} = vec4(0.0);", f"    vec4 s{j} = vec4(0.0);"]
    fs += ["    for (int y = 0; y < S; ++y) {",
           "        for (int x = 0; x < S; ++x) {",
           "            ivec2 q = base + ivec2(x, y);"]
    for j in range(n):
        fs += [f"            vec4 c{j} = texelFetch(src{j}, q, 0);"]
    # mean = first covered sample + mean of the differences to it: exact for constants
    fs += [f"            if (c{last}.{_XYZW[cov_comp]} > 0.5) {{",
           "                if (n == 0.0) {"]
    for j in range(n):
        fs += [f"                    r{j} = c{j};"]
    fs += ["                }"]
    for j in range(n):
        fs += [f"                s{j} += c{j} - r{j};"]
    fs += ["                n += 1.0;",
           "            }",
           "        }",
           "    }"]
    for j in range(n):
        fs += [f"    vec4 m{j} = n > 0.0 ? r{j} + s{j} / n : vec4(0.0);"]
    fs += [f"    m{last}.{_XYZW[cov_comp]} = n / float(S * S);"]
    for j, k in enumerate(comps):
        swz = "" if k == 4 else "." + _XYZW[:k]
        fs += [f"    dst{j} = m{j}{swz};"]
    fs += ["}"]
    return vs, "\n".join(fs) + "\n"


def _program(ctx, kind: str, channels: int, arg):
    key = (kind, channels, arg)
    prog = _PROGRAMS.get(key)
    if prog is None:
        if kind == "draw":
            vs, fs = _draw_source(channels, arg)
        else:
            vs, fs = _reduce_source(channels, arg)
        prog = ctx.program(vertex_shader=vs, fragment_shader=fs)
        _PROGRAMS[key] = prog
    return prog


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


def _face_data(uv, attributes, faces, size_samples, snap, conservative):
    """Vertex buffer data (3 F, floats) for the non-degenerate faces and their sample bboxes.

    Returns (data float32 (F, 3, n), lo (F, 2), hi (F, 2)) where lo/hi bound the drawn
    triangle in global sample units.
    """
    channels = attributes.shape[1]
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
    names = ["in_pos", "in_minv"] + (["in_box"] if conservative else [])
    for g in range((channels + 3) // 4):
        names += [f"in_a{g}", f"in_d{g}", f"in_e{g}"]
    return names


# --------------------------------------------------------------------------- rasterize

def rasterize(uv, attributes, faces, resolution, *, supersample: int = 1,
              conservative: bool = False, tile_size: int | None = None) -> Raster:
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
    uv = _check_uv(uv)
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
    faces = _check_index(faces, uv.shape[0], 3, "faces")
    h, w = _resolution(resolution)
    ss = _check_supersample(supersample)
    if tile_size is None:
        tile = max(1, DEFAULT_TILE_SAMPLES // ss)
    elif isinstance(tile_size, (int, np.integer)) and tile_size >= 1:
        tile = int(tile_size)
    else:
        raise ValueError(f"tile_size: expected a positive int, got {tile_size!r}")

    ctx = gl_context()
    limit = int(ctx.info["GL_MAX_TEXTURE_SIZE"])
    if tile * ss > limit:
        tile = limit // ss
    values = np.zeros((h, w, channels), np.float32)
    coverage = np.zeros((h, w), np.float32)
    if faces.shape[0] == 0:
        return Raster(values, coverage)

    snap = float(2 ** _snap_bits(ctx))
    data, lo, hi = _face_data(uv, attributes, faces, (w * ss, h * ss), snap, conservative)
    if data.shape[0] == 0:
        return Raster(values, coverage)
    _render_tiles(ctx, data, lo, hi, channels, conservative, (h, w), ss, tile, values, coverage)
    return Raster(values, coverage)


def _render_tiles(ctx, data, lo, hi, channels, conservative, hw, ss, tile, values, coverage):
    import moderngl

    h, w = hw
    comps = _layout(channels)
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

    draw = _program(ctx, "draw", channels, bool(conservative))
    reduce_ = _program(ctx, "reduce", channels, ss)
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
        fbo_big = ctx.framebuffer(color_attachments=big)
        fbo_small = ctx.framebuffer(color_attachments=small)
        released += [fbo_big, fbo_small]
        empty_vao = ctx.vertex_array(reduce_, [])
        released.append(empty_vao)
        for j in range(len(comps)):
            reduce_[f"src{j}"].value = j
        draw["scale"].value = (2.0 / vp, 2.0 / vp)
        if whole:
            draw["vp_origin"].value = (0.0, 0.0)
        ctx.disable(moderngl.DEPTH_TEST | moderngl.BLEND | moderngl.CULL_FACE)

        corner = np.arange(3, dtype=np.uint32)
        for ty in range((h + tile - 1) // tile):
            for tx in range((w + tile - 1) // tile):
                sel = np.flatnonzero((tx0 <= tx) & (tx <= tx1) & (ty0 <= ty) & (ty <= ty1))
                if sel.size == 0:
                    continue
                idx = (sel.astype(np.uint32)[:, None] * 3 + corner).ravel()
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
                    fbo_big.clear(0.0, 0.0, 0.0, 0.0)
                    fbo_big.viewport = (ox - x0, oy - y0, vp, vp)
                    draw["tile_origin"].value = (float(x0), float(y0))
                    vao.render(moderngl.TRIANGLES)
                finally:
                    vao.release()
                    ibo.release()
                fbo_small.use()
                fbo_small.viewport = (0, 0, tw, th)
                for j, t in enumerate(big):
                    t.use(location=j)
                empty_vao.render(moderngl.TRIANGLES, vertices=3)
                r0, c0 = ty * tile, tx * tile
                rh, rw = min(th, h - r0), min(tw, w - c0)
                _read_tile(fbo_small, comps, channels, rw, rh,
                           values[r0:r0 + rh, c0:c0 + rw], coverage[r0:r0 + rh, c0:c0 + rw])
    finally:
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


# --------------------------------------------------------------------------- lines

def _line_triangles(p: np.ndarray, segments: np.ndarray, width: float, caps: str):
    """Triangles (T, 3, 2) in output-texel units covering the segments ``p[segments]``."""
    a, b = p[segments[:, 0]], p[segments[:, 1]]
    d = b - a
    length = np.linalg.norm(d, axis=1)
    ok = length > 0.0
    t = np.zeros_like(d)
    t[ok] = d[ok] / length[ok, None]
    n = np.stack([-t[:, 1], t[:, 0]], axis=1)
    half = 0.5 * width
    if caps == "square":
        a, b = a - t * half, b + t * half
    a, b, n = a[ok], b[ok], n[ok] * half
    quads = [np.stack([a - n, a + n, b + n], axis=1), np.stack([a - n, b + n, b - n], axis=1)]
    tris = np.concatenate(quads, axis=0) if a.shape[0] else np.zeros((0, 3, 2))
    if caps == "round" and segments.shape[0]:
        centres = p[np.unique(segments.ravel())]
        k = ROUND_CAP_SIDES
        # circumradius of the regular k-gon whose area equals the disc's
        r = half * math.sqrt(2.0 * math.pi / (k * math.sin(2.0 * math.pi / k)))
        ang = 2.0 * math.pi * np.arange(k) / k
        ring = r * np.stack([np.cos(ang), np.sin(ang)], axis=1)           # (k, 2)
        fan = np.stack([np.zeros(k - 2, np.int64), np.arange(1, k - 1), np.arange(2, k)], axis=1)
        discs = centres[:, None, None, :] + ring[fan][None]                # (P, k-2, 3, 2)
        tris = np.concatenate([tris, discs.reshape(-1, 3, 2)], axis=0)
    return tris


def rasterize_lines(uv, segments, resolution, width_px: float, *, supersample: int = 4,
                    caps: str = "round", tile_size: int | None = None) -> np.ndarray:
    """Anti-aliased coverage of line segments of a given width (for thin crack lines).

    Each segment becomes a quad (two triangles) expanded by ``width_px / 2`` on either side
    in texel space, optionally with caps, drawn through :func:`rasterize`; overlapping
    pieces (joints, crossings) are a union, not a sum.

    Parameters
    ----------
    uv : array_like
        (K, 2) float endpoint coordinates (glTF: (0, 0) top-left, v down).
    segments : array_like
        (S, 2) int endpoint indices into ``uv``.
    resolution : int or (int, int)
        Output size, an int or ``(H, W)`` in texels.
    width_px : float
        Full line width in output texels (> 0).  Lines narrower than one sample
        (``width_px · supersample < 1``) can break up; raise ``supersample`` for them.
    supersample : int, optional
        Samples per texel edge (default 4, i.e. 16 coverage levels).
    caps : {"round", "square", "butt"}, optional
        End caps: a disc of the line's width at every endpoint (default; joins polylines
        smoothly), a half-width extension, or none.  Zero-length segments draw only their
        caps.
    tile_size : int, optional
        As for :func:`rasterize`.

    Returns
    -------
    numpy.ndarray
        (H, W) float32 coverage in [0, 1].
    """
    uv = _check_uv(uv)
    segments = _check_index(segments, uv.shape[0], 2, "segments")
    h, w = _resolution(resolution)
    if not (np.isfinite(width_px) and width_px > 0):
        raise ValueError(f"width_px: expected a positive width in texels, got {width_px!r}")
    if caps not in ("round", "square", "butt"):
        raise ValueError(f"caps: expected 'round', 'square' or 'butt', got {caps!r}")
    scale = np.array([w, h], np.float64)
    tris = _line_triangles(uv * scale, segments, float(width_px), caps)
    if tris.shape[0] == 0:
        _check_supersample(supersample)
        return np.zeros((h, w), np.float32)
    tri_uv = (tris / scale).reshape(-1, 2)
    ones = np.ones((tri_uv.shape[0], 1), np.float32)
    tri_faces = np.arange(tri_uv.shape[0], dtype=np.int64).reshape(-1, 3)
    return rasterize(tri_uv, ones, tri_faces, (h, w), supersample=supersample,
                     tile_size=tile_size).coverage
