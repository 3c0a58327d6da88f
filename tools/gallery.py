"""Bake every preset on its built-in asset and write one preview image per preset, and
every preset that tiles as a tileable material.

    python tools/gallery.py [--out docs/gallery] [--size 160] [--quick] [--no-tiles]
                            [--only-tiles] [--tile-presets mud,wood-grain]

The previews (``<preset>.png``, 2 views each, small so they can be committed) are what the
README's gallery shows.  ``tiles/<preset>.png`` shows each tileable material's base colour
repeated 2 × 2 (``size`` per tile: look for seams) next to its maps — normal, height,
crack mask, AO, cell id, crack age.  Baking uses each preset's own settings (``--quick``
shrinks them for a smoke test).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402

from baker.app.api import bake_asset, write_asset  # noqa: E402
from baker.app.presets import list_presets  # noqa: E402
from baker.app.presets import load_preset  # noqa: E402
from baker.app.preview import render_preview  # noqa: E402
from baker.formats.images import stored_values, write_png8  # noqa: E402
from baker.package.gather import gather  # noqa: E402

#: The maps beside a tile's 2 × 2 base colour, in two rows of three.
TILE_MAPS = ("normal", "height", "crack_mask", "ao", "cell_id", "crack_age")


def _shrink(img, k: int):
    """(H, W, C) → (H / k, W / k, 3) by k × k box means (grey maps as RGB)."""
    h, w = img.shape[0] // k * k, img.shape[1] // k * k
    img = img[:h, :w].reshape(h // k, k, w // k, k, -1).mean(axis=(1, 3))
    return np.repeat(img, 3, axis=2) if img.shape[2] == 1 else img[..., :3]


def tile_sheet(baked, size: int):
    """The contact sheet of a tile: (2 size, 5 size, 3) — the base colour (sRGB) repeated
    2 × 2, then the maps in :data:`TILE_MAPS` (their stored texels)."""
    r = baked.result
    k = max(1, r.maps["normal"].texels.shape[1] // size)
    pkg = gather(r, colors=baked.preset.colors)
    base = _shrink(stored_values(pkg.maps.base_color.pixels, "png8"), k)
    sheet = np.zeros((2 * size, 5 * size, 3))
    sheet[:, :2 * size] = np.tile(base, (2, 2, 1))[:2 * size, :2 * size]
    for i, key in enumerate(TILE_MAPS):
        m = _shrink(r.maps[key].texels.astype(np.float64), k)[:size, :size]
        row, col = divmod(i, 3)
        sheet[row * size:(row + 1) * size, (2 + col) * size:(3 + col) * size] = m
    return sheet


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "gallery"))
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--quick", action="store_true", help="tiny bakes (smoke test)")
    ap.add_argument("--no-tiles", action="store_true", help="skip the tileable materials")
    ap.add_argument("--only-tiles", action="store_true", help="only the tileable materials")
    ap.add_argument("--tile-triangles", type=int,
                    help="simulation triangles of each tile (default: the preset's)")
    ap.add_argument("--tile-presets", help="comma-separated presets to tile (default: every "
                    "one that tiles; those that do not are skipped)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tiny = ["bake.resolution=128", "bake.sim_triangles=2000", "bake.supersample=1",
            "asset.edge=0.03"]
    with tempfile.TemporaryDirectory() as tmp:
        for name, _ in ([] if a.only_tiles else list_presets()):
            t = time.perf_counter()
            baked = bake_asset(None, name, overrides=tiny if a.quick else [], seed=1)
            written = write_asset(baked, Path(tmp) / name, formats=("glb",))
            render_preview(written.assets["glb"], out / f"{name}.png", size=a.size, views=2)
            print(f"{name}_s: {time.perf_counter() - t:.2f}")
    if not a.no_tiles:
        (out / "tiles").mkdir(exist_ok=True)
        names = a.tile_presets.split(",") if a.tile_presets else [n for n, _ in list_presets()]
        for name in names:
            if load_preset(name).tile_refusal():
                continue
            t = time.perf_counter()
            res = a.size * (1 if a.quick else 4)
            over = [f"tile.resolution={res}"] + (["tile.triangles=300"] if a.quick else [])
            if a.tile_triangles and not a.quick:
                over.append(f"tile.triangles={a.tile_triangles}")
            baked = bake_asset(None, name, overrides=over, seed=1, tile=True)
            write_png8(out / "tiles" / f"{name}.png", tile_sheet(baked, a.size), "sRGB")
            print(f"tile_{name}_s: {time.perf_counter() - t:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
