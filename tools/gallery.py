"""Bake every preset on its built-in asset and write one preview image per preset.

    python tools/gallery.py [--out docs/gallery] [--size 160] [--quick]

The previews (``<preset>.png``, 2 views each, small so they can be committed) are what the
README's gallery shows.  Baking uses each preset's own settings (``--quick`` shrinks them
for a smoke test).
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.app.api import bake_asset, write_asset  # noqa: E402
from baker.app.presets import list_presets  # noqa: E402
from baker.app.preview import render_preview  # noqa: E402


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(Path(__file__).resolve().parents[1] / "docs" / "gallery"))
    ap.add_argument("--size", type=int, default=160)
    ap.add_argument("--quick", action="store_true", help="tiny bakes (smoke test)")
    a = ap.parse_args(argv)
    out = Path(a.out)
    out.mkdir(parents=True, exist_ok=True)
    tiny = ["bake.resolution=128", "bake.sim_triangles=2000", "bake.supersample=1",
            "asset.edge=0.03"]
    with tempfile.TemporaryDirectory() as tmp:
        for name, _ in list_presets():
            t = time.perf_counter()
            baked = bake_asset(None, name, overrides=tiny if a.quick else [], seed=1)
            written = write_asset(baked, Path(tmp) / name, formats=("glb",))
            render_preview(written.assets["glb"], out / f"{name}.png", size=a.size, views=2)
            print(f"{name}_s: {time.perf_counter() - t:.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
