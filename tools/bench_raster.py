"""Benchmark of the baker's rasteriser and texture files; prints one ``name: value`` line each.

    python tools/bench_raster.py            # full sizes (2048², 100k triangles)
    python tools/bench_raster.py --quick    # tiny sizes, for a smoke test

Figures (best of ``--repeat`` runs, after one warm-up run that compiles the shaders):

* ``renderer`` — the GL_RENDERER string the figures were measured on;
* ``raster_2048_ss4_100k_ms`` — :func:`baker.pipeline.raster.rasterize` of 100,000 random small
  triangles (own vertices, edge ≈ 8 texels) with 4 float attributes at 2048², 4× supersampling
  (8192² samples in 16 tiles);
* ``dilate_2048_ms`` — :func:`baker.pipeline.pad.dilate` of that raster's RGBA values, 16 px;
* ``write_png8_2048_ms`` — an 8-bit RGBA PNG of those values;
* ``write_exr_2048_ms`` — a float32 RGBA EXR (ZIP) of the same.

With ``--quick`` the sizes shrink to 256² and 2,000 triangles; the names keep the full-size
labels' shape but carry the actual size (e.g. ``raster_256_ss4_2k_ms``).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.formats import images  # noqa: E402
from baker.pipeline import pad, raster  # noqa: E402


def best_of(fn, repeat: int) -> float:
    best = float("inf")
    for _ in range(repeat):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def random_triangles(n: int, size_texels: float, res: int, seed: int = 0):
    rng = np.random.default_rng(seed)
    centres = rng.random((n, 1, 2))
    tri = centres + rng.normal(scale=size_texels / res, size=(n, 3, 2))
    uv = tri.reshape(-1, 2)
    attrs = rng.random((uv.shape[0], 4)).astype(np.float32)
    return uv, attrs, np.arange(uv.shape[0]).reshape(-1, 3)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="tiny sizes (smoke test)")
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    res, n = (256, 2000) if args.quick else (2048, 100_000)
    label = f"{n // 1000}k"
    uv, attrs, faces = random_triangles(n, 8.0, res)

    print(f"renderer: {raster.renderer_info()}")
    r = raster.rasterize(uv, attrs, faces, res, supersample=4)          # warm-up
    t = best_of(lambda: raster.rasterize(uv, attrs, faces, res, supersample=4), args.repeat)
    print(f"raster_{res}_ss4_{label}_ms: {t * 1e3:.0f}")
    width = pad.padding_for(res)
    t = best_of(lambda: pad.dilate(r.values, r.coverage, width), args.repeat)
    print(f"dilate_{res}_ms: {t * 1e3:.0f}")
    img = np.clip(pad.dilate(r.values, r.coverage, width), 0.0, 1.0)
    with tempfile.TemporaryDirectory() as tmp:
        t = best_of(lambda: images.write_png8(Path(tmp) / "a.png", img, "raw"), args.repeat)
        print(f"write_png8_{res}_ms: {t * 1e3:.0f}")
        t = best_of(lambda: images.write_exr(Path(tmp) / "a.exr", img, "raw"), args.repeat)
        print(f"write_exr_{res}_ms: {t * 1e3:.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
