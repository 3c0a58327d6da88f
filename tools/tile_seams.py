"""The seam check of tileable materials, every tiling preset at several sizes; prints one
``name: value`` line per figure.

    python tools/tile_seams.py [--sizes 256,512,2048] [--triangles 6000] [--seeds 1] [--quick]

For each preset that tiles, size and map: the mean absolute step across the wrap (last
column → first, last row → first) over the mean step between neighbouring interior
columns / rows (the issue's check: ≤ 1.2), per axis —
``<preset>_<size>_<map>_<axis>: ratio``; per preset and size the worst map
(``..._worst``), the median over maps and axes (``..._median``), and the same ratio
against the four pairs beside the border (``..._near_worst``), which a crack running
along the border raises as it raises the border's own step.  The tiles are cut where
every map is smooth (``baker.pipeline.tile_cut``), so the ratios are those of the
shipped maps; ``..._pass`` counts the map-axes at or under 1.2.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.app.api import bake_asset  # noqa: E402
from baker.app.presets import list_presets, load_preset  # noqa: E402
from baker.pipeline.tile_draw import seam_steps  # noqa: E402

def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="256,512,2048")
    ap.add_argument("--triangles", type=int, default=6000)
    ap.add_argument("--seeds", default="1")
    ap.add_argument("--presets", help="comma-separated presets (default: every one that tiles)")
    ap.add_argument("--quick", action="store_true", help="64², 300 triangles (smoke test)")
    a = ap.parse_args(argv)
    sizes = [64] if a.quick else [int(s) for s in a.sizes.split(",")]
    tri = 300 if a.quick else a.triangles
    seeds = [int(s) for s in a.seeds.split(",")]
    names = [n for n, _ in list_presets() if not load_preset(n).tile_refusal()]
    if a.presets:
        names = [n for n in a.presets.split(",") if n in names]
    for name in names:
        n_tri = tri
        for size in sizes:
            ratios, near, worst = [], [], (0.0, "")
            for seed in seeds:
                r = bake_asset(None, name, seed=seed, tile=True,
                               overrides=[f"tile.resolution={size}", f"tile.triangles={n_tri}"])
                for key, m in r.result.maps.items():
                    for axis, (w, i, nb) in seam_steps(m.texels).items():
                        if i <= 1e-9:
                            continue
                        ratios.append(w / i)
                        near.append(w / max(nb, 1e-12))
                        if len(seeds) == 1:
                            print(f"{name}_{size}_{key}_{axis}: {w / i:.3f}")
                        worst = max(worst, (w / i, f"{key}_{axis}"))
            passed = sum(x <= 1.2 for x in ratios)
            print(f"{name}_{size}_pass: {passed}/{len(ratios)}")
            print(f"{name}_{size}_worst: {worst[0]:.3f}")
            print(f"{name}_{size}_worst_map: {worst[1]}")
            print(f"{name}_{size}_median: {np.median(ratios):.3f}")
            print(f"{name}_{size}_near_worst: {max(near):.3f}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
