"""Simulate uniform-shrinkage mud on the built-in plane and write a PNG of its cracks.

This is the stand-in for the baking CLI until it exists: a quick way to see the
simulation.  The picture is a top view: cells shaded by their crack-bounded region,
cracks drawn dark with a width that follows crack age (older = wider), as a Fig. 11
preview.  Written with OpenImageIO to a temporary name, then renamed.

Usage: ``crackbake-sim-demo [-o cracks.png] [--cells 99] [--seed 1] [--size 1024]``
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time

import numpy as np

from sim import CrackMesh, SimParams, UniformShrinkage, primitives, simulate


def draw_segments(segments: np.ndarray, width_px: np.ndarray, size: int, extent: float
                  ) -> np.ndarray:
    """Coverage image (size, size) float32 of 2-D segments (E, 2, 2) in [−extent/2, extent/2].

    Each segment is sampled every ¼ pixel and every sample splats a disk of its width
    (anti-aliased by a one-pixel ramp).  Good enough for a preview; the baker rasterises.
    """
    img = np.zeros((size, size), np.float32)
    scale = size / extent
    pts = (segments + 0.5 * extent) * scale  # pixel units
    for (p, q), w in zip(pts, width_px):
        n = max(int(np.linalg.norm(q - p) * 4) + 1, 2)
        s = np.linspace(0, 1, n)[:, None]
        c = p + s * (q - p)
        r = int(np.ceil(w / 2 + 1))
        ox, oy = np.meshgrid(np.arange(-r, r + 1), np.arange(-r, r + 1), indexing="ij")
        cx = np.floor(c[:, 0]).astype(int)
        cy = np.floor(c[:, 1]).astype(int)
        px = cx[:, None, None] + ox
        py = cy[:, None, None] + oy
        d = np.hypot(px + 0.5 - c[:, 0, None, None], py + 0.5 - c[:, 1, None, None])
        cov = np.clip(w / 2 + 0.5 - d, 0, 1)
        ok = (px >= 0) & (px < size) & (py >= 0) & (py < size)
        np.maximum.at(img, (size - 1 - py[ok], px[ok]), cov[ok].astype(np.float32))
    return img


def write_png(path: str, rgb: np.ndarray) -> None:
    """Write an 8-bit sRGB PNG via OpenImageIO (temporary file, then rename)."""
    import OpenImageIO as oiio

    h, w, c = rgb.shape
    d = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".png", dir=d)
    os.close(fd)
    try:
        out = oiio.ImageOutput.create(tmp)
        if out is None:
            raise OSError(f"{path}: OpenImageIO cannot write PNG: {oiio.geterror()}")
        spec = oiio.ImageSpec(w, h, c, oiio.UINT8)
        spec.attribute("oiio:ColorSpace", "sRGB")
        if not out.open(tmp, spec) or not out.write_image(rgb):
            raise OSError(f"{path}: writing failed: {out.geterror()}")
        out.close()
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("-o", "--out", default="cracks.png", help="output PNG (default cracks.png)")
    ap.add_argument("--cells", type=int, default=99,
                    help="grid cells per side: 2·cells² triangles (99 → 19,602, Fig. 11)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--size", type=int, default=1024, help="image size in pixels")
    ap.add_argument("--toughness", type=float, default=SimParams().toughness)
    ap.add_argument("--alpha", type=float, default=0.85)
    a = ap.parse_args(argv)
    try:
        params = SimParams(toughness=a.toughness, alpha=a.alpha)
        pos, faces = primitives.plane(a.cells, rng=a.seed)
    except ValueError as e:
        print(f"crackbake-sim-demo: {e}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    res = simulate(CrackMesh(pos, faces), params, [UniformShrinkage(1.0, jitter=0.05)],
                   seed=a.seed)
    dt = time.perf_counter() - t0
    seg = res.crack_segments()[:, :, :2]
    age = 1.0 - res.crack_event / max(res.n_events, 1)
    width = (1.5 + 3.0 * age) * a.size / 1024
    ink = draw_segments(seg, width, a.size, 1.0)
    mud = np.array([0.72, 0.58, 0.42], np.float32)
    gap = np.array([0.18, 0.12, 0.08], np.float32)
    rgb = mud[None, None] * (1 - ink[..., None]) + gap[None, None] * ink[..., None]
    write_png(a.out, (np.clip(rgb, 0, 1) * 255 + 0.5).astype(np.uint8))
    print(f"{a.out}: {faces.shape[0]} triangles, {res.n_events} crack events, "
          f"{res.crack_roots.shape[0]} crack edges, length {res.crack_length():.2f}, "
          f"{dt:.2f} s ({res.stop_reason})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
