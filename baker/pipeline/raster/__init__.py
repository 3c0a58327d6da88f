"""Triangle and line rasterisation in UV space with moderngl over EGL (the baker's GPU adapter).

Modules: :mod:`.context` (the EGL context), :mod:`.glsl` (the generated shaders),
:mod:`.triangles` (:func:`rasterize`), :mod:`.lines` (:func:`rasterize_lines`).  The only
moderngl importer besides the preview renderer (:mod:`baker.app.preview.render`).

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
* Owners (``owner=``, a UV chart per face, and optionally a ``prior`` owner per texel):
  each texel averages only its owner's samples, and a face of the prior owner wins its
  texel's samples over other owners' faces whatever the order (a depth test), so no texel
  mixes two charts (:mod:`baker.pipeline.charts`).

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

Testing: ``tests/baker/pipeline/test_raster.py`` (analytic areas, exact constants, linear
ramps, the row orientation, anti-aliased edges, tile independence, the failure without
EGL).
"""

from .context import EGLUnavailable, gl_context, renderer_info
from .lines import ROUND_CAP_SIDES, rasterize_line_values, rasterize_lines
from .triangles import (
                        CONSERVATIVE_EPS,
                        DEFAULT_TILE_SAMPLES,
                        MAX_CHANNELS,
                        MAX_SNAP_BITS,
                        MAX_SUPERSAMPLE,
                        Raster,
                        rasterize,
)

__all__ = ["CONSERVATIVE_EPS", "DEFAULT_TILE_SAMPLES", "EGLUnavailable", "MAX_CHANNELS",
           "MAX_SNAP_BITS", "MAX_SUPERSAMPLE", "ROUND_CAP_SIDES", "Raster", "gl_context",
           "rasterize", "rasterize_line_values", "rasterize_lines", "renderer_info"]
