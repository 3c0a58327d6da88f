"""A million-triangle scan through the baker: time and peak memory of each stage.

    python tools/bench_large.py [--triangles 1000000] [--resolution 256] [--soup]

The scan is made here: an icosphere subdivided until it has at least ``--triangles``
faces, its vertices pushed along the normal by seeded noise (a rough, scanned-looking
ball), written as a binary PLY (``--soup``: as an unindexed STL triangle soup, which the
loader must weld), then baked with the mud preset (draft quality) from the file, as a user
would.  The loader repairs the full mesh (vectorised), and the output mesh is simplified
before anything global (unwrap, simulation mesh) runs.  One printed line per figure,
``name: value``; peak RSS is the process's high-water mark (``ru_maxrss``) after each stage.
"""

from __future__ import annotations

import argparse
import resource
import sys
import tempfile
import time
from pathlib import Path

import numpy as np


def peak_rss_mib() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # Linux: KiB


def noisy_sphere(triangles: int, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """(positions, faces) of a unit icosphere with ≥ ``triangles`` faces, roughened by
    1 % radial noise over a few octaves (deterministic)."""
    import trimesh

    level = 0
    while 20 * 4**level < triangles:
        level += 1
    s = trimesh.creation.icosphere(subdivisions=level)
    pos = np.asarray(s.vertices, np.float64)
    rng = np.random.default_rng(seed)
    bump = np.zeros(pos.shape[0])
    for octave in range(4):
        k = rng.normal(size=(8, 3)) * (2.0 ** octave) * 2.0
        phase = rng.uniform(0, 2 * np.pi, 8)
        bump += np.sin(pos @ k.T + phase).sum(axis=1) / (2.0 ** octave) / 8.0
    bump += rng.normal(scale=0.05, size=pos.shape[0])
    pos *= (1.0 + 0.01 * bump)[:, None]
    return pos, np.asarray(s.faces, np.int64)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--triangles", type=int, default=1_000_000)
    ap.add_argument("--resolution", type=int, default=256)
    ap.add_argument("--preset", default="mud")
    ap.add_argument("--soup", action="store_true", help="write an unindexed STL soup")
    ap.add_argument("--set", action="append", default=[], help="extra preset overrides")
    args = ap.parse_args(argv)

    import trimesh

    from baker.app.api import bake_asset, write_asset
    from baker.pipeline.load import load_mesh

    t = time.perf_counter()
    pos, faces = noisy_sphere(args.triangles)
    print(f"scan_triangles: {faces.shape[0]}")
    print(f"make_seconds: {time.perf_counter() - t:.2f}")
    with tempfile.TemporaryDirectory(prefix="crackbake-large-") as tmp:
        path = Path(tmp) / ("scan.stl" if args.soup else "scan.ply")
        trimesh.Trimesh(pos, faces, process=False).export(str(path))
        del pos, faces
        print(f"file_mib: {path.stat().st_size / 2**20:.1f}")
        base = peak_rss_mib()
        print(f"peak_rss_before_load_mib: {base:.0f}")
        t = time.perf_counter()
        mesh = load_mesh(path)
        print(f"load_repair_seconds: {time.perf_counter() - t:.2f}")
        print(f"peak_rss_after_load_mib: {peak_rss_mib():.0f}")
        print("repairs: " + (", ".join(f"{k}={v}" for k, v in mesh.repairs.items() if v)
                             or "none"))
        t = time.perf_counter()
        baked = bake_asset(mesh, args.preset, overrides=["quality=draft",
                                                         f"bake.resolution={args.resolution}",
                                                         *args.set])
        res = baked.result
        print(f"bake_seconds: {time.perf_counter() - t:.2f}")
        for stage, secs in res.timings.items():
            print(f"stage_{stage}_seconds: {secs:.2f}")
        print(f"output_faces: {res.L.faces.shape[0]}")
        print(f"sim_triangles: {res.sim.faces.shape[0]}")
        print(f"peak_rss_after_bake_mib: {peak_rss_mib():.0f}")
        t = time.perf_counter()
        write_asset(baked, Path(tmp) / "out", formats=("glb",))
        print(f"write_seconds: {time.perf_counter() - t:.2f}")
        print(f"peak_rss_mib: {peak_rss_mib():.0f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
