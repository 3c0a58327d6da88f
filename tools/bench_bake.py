"""Benchmark of the baking pipeline; prints one ``name: value`` line per figure.

    python tools/bench_bake.py            # 20k simulated triangles, 2048² maps
    python tools/bench_bake.py --quick    # tiny sizes (smoke test)
    python tools/bench_bake.py --large    # 4096² maps at ~300k simulation triangles (minutes)

The input is a procedural bumpy sphere (5,120 triangles) simplified to a 2,000-face
output mesh L, unwrapped with xatlas, refined to ~20k simulation triangles, cracked with
uniform-shrinkage mud (finished cracks, gaps, walls) and baked at 2048² with 2×
supersampling.  Figures: the bake's stages (``load_s``, ``simplify_s``, ``unwrap_s``,
``sim_mesh_s``, ``simulate_s``, ``post_s``, ``assemble_s``, ``rasterize_s`` — all maps in one
pass —, ``pad_s``, ``maps_s``), ``bake_s`` (all of them), ``gather_s`` (the asset package),
``write_s`` (textures, .glb, records), ``total_s``, plus ``sim_triangles`` and
``crack_events``; the renderer is printed as ``renderer`` (llvmpipe here).  One warm-up
bake at a tiny size first (JIT, GL context).

Then a tileable material (``--no-tile`` skips it): a 2048² mud tile at ~80,000 simulated
triangles (the issue's target: ≤ 15 s), ``tile_<stage>_s`` per stage, ``tile_bake_s``,
``tile_write_s`` (maps, the glTF sample, cracks.json), ``tile_total_s``,
``tile_sim_triangles`` and ``tile_crack_events``.

``--large`` (issue 13) bakes the sphere at 4096² from ~300,000 simulation triangles
(output mesh 8,000 faces); the figures are the same.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.formats.write import write_package  # noqa: E402
from baker.package.gather import gather  # noqa: E402
from baker.pipeline import raster  # noqa: E402
from baker.pipeline.bake import bake  # noqa: E402
from baker.pipeline.load import load_mesh_arrays  # noqa: E402
from baker.pipeline.settings import BakeSettings, Pass  # noqa: E402
from sim import SimParams, UniformShrinkage, primitives  # noqa: E402


def bumpy_sphere():
    pos, faces = primitives.icosphere(4)
    pos = pos * (1 + 0.05 * np.sin(5 * pos[:, :1]) * np.cos(4 * pos[:, 1:2]))
    return load_mesh_arrays(pos, faces, name="bench")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--no-tile", action="store_true", help="skip the tileable material")
    ap.add_argument("--large", action="store_true", help="4096² at ~300k simulation triangles")
    ap.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                    help="preset override of the tile bake (e.g. sim.integrator=chebyshev)")
    a = ap.parse_args(argv)
    passes = [Pass(SimParams(), (UniformShrinkage(1.0, jitter=0.05),))]
    mesh = bumpy_sphere()
    with tempfile.TemporaryDirectory() as tmp:
        warm = bake(mesh, passes=passes, seed=1,
                    settings=BakeSettings(resolution=64, sim_triangles=2000, output_faces=500))
        write_package(gather(warm), Path(tmp) / "warm")
        if a.large:
            s = BakeSettings(resolution=4096, sim_triangles=300_000, output_faces=8000)
        else:
            s = BakeSettings(resolution=256 if a.quick else 2048,
                             sim_triangles=3000 if a.quick else 20000,
                             output_faces=500 if a.quick else 2000)
        t0 = time.perf_counter()
        res = bake(mesh, passes=passes, settings=s, seed=1)
        t1 = time.perf_counter()
        pkg = gather(res)
        t2 = time.perf_counter()
        write_package(pkg, Path(tmp) / "out")
        t3 = time.perf_counter()
    print(f"renderer: {raster.renderer_info()}")
    for k, v in res.timings.items():
        print(f"{k}_s: {v:.3f}")
    print(f"bake_s: {t1 - t0:.3f}")
    print(f"gather_s: {t2 - t1:.3f}")
    print(f"write_s: {t3 - t2:.3f}")
    print(f"total_s: {t3 - t0:.3f}")
    print(f"sim_triangles: {res.sim.faces.shape[0]}")
    print(f"crack_events: {res.sim.n_events}")
    if not a.no_tile:
        bench_tile(a.quick, a.set)
    return 0


def bench_tile(quick: bool, extra: list[str] = ()) -> None:
    """The tileable-material figures (module notes)."""
    from baker.app.api import bake_asset, write_asset

    with tempfile.TemporaryDirectory() as tmp:
        warm = bake_asset(None, "mud", seed=1, tile=True,
                          overrides=["tile.resolution=64", "tile.triangles=1000"])
        write_asset(warm, Path(tmp) / "warm")
        over = ["tile.resolution=256", "tile.triangles=2000"] if quick else \
            ["tile.resolution=2048", "tile.triangles=80000"]
        over = over + list(extra)
        t0 = time.perf_counter()
        baked = bake_asset(None, "mud", seed=1, tile=True, overrides=over)
        t1 = time.perf_counter()
        write_asset(baked, Path(tmp) / "tile")
        t2 = time.perf_counter()
    res = baked.result
    for k, v in res.timings.items():
        print(f"tile_{k}_s: {v:.3f}")
    print(f"tile_bake_s: {t1 - t0:.3f}")
    print(f"tile_write_s: {t2 - t1:.3f}")
    print(f"tile_total_s: {t2 - t0:.3f}")
    print(f"tile_sim_triangles: {res.sim.faces.shape[0]}")
    print(f"tile_crack_events: {res.sim.n_events}")


if __name__ == "__main__":
    sys.exit(main())
