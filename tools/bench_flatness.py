"""Flatness of baked normal maps away from cracks; prints one ``name: value`` line per figure.

    python tools/bench_flatness.py            # sphere + mud, monkey + wood-grain, fuze + mud
                                              # (new atlas and keep_uvs)
    python tools/bench_flatness.py --quick    # the built-in sphere only, 128²

Far from any crack a baked tangent-space normal map must be flat, (0, 0, 1): there the
cracked surface is the smooth input surface, and L's interpolated normals are its base.
For each case the bake (``--quality``, default draft; 256², seed 1) is measured on the texels fully
covered by L's islands, at least ``--away`` texels from any crack texel (crack mask > 0)
and from any island border: ``<case>_tilt_median_deg``, ``_p95_deg``, ``_p99_deg``
(angle between the texel's normal and +Z) and ``_texels`` (how many were measured).
Cases whose mesh file is absent (the ``../shared/meshes`` folder) are skipped, saying so.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from baker.app.api import bake_asset  # noqa: E402
from baker.pipeline.load import load_mesh_arrays  # noqa: E402
from sim import primitives  # noqa: E402

MESHES = Path(__file__).resolve().parents[2] / "shared" / "meshes"


def flat_tilts(result, away: float = 6.0) -> np.ndarray:
    """(n,) tilt in degrees of the normal map's texels ≥ ``away`` texels from any crack
    texel and from any texel not fully covered (island borders, background)."""
    from scipy.ndimage import distance_transform_edt

    n = result.maps["normal"].values()
    mask = result.maps["crack_mask"].values()[..., 0]
    far = distance_transform_edt(mask <= 0) >= away
    inside = distance_transform_edt(result.coverage >= 1.0 - 1e-6) >= 2.0
    sel = far & inside
    nz = n[..., 2] / np.maximum(np.linalg.norm(n, axis=-1), 1e-12)
    return np.degrees(np.arccos(np.clip(nz[sel], -1.0, 1.0)))


def smooth_sphere():
    """An icosphere finer than L (5,120 faces, simplified to 2,000 and S lifted back)."""
    pos, faces = primitives.icosphere(4)
    return load_mesh_arrays(pos, faces, name="sphere")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--away", type=float, default=6.0)
    ap.add_argument("--quality", default="draft",
                    help="the presets' tier (default draft; 'none': the presets' own values)")
    a = ap.parse_args(argv)
    res = 128 if a.quick else 256
    cases = [("sphere_mud", smooth_sphere(), "mud", [])]
    if not a.quick:
        cases += [("monkey_wood_grain", MESHES / "monkey.glb", "wood-grain", []),
                  ("fuze_mud", MESHES / "fuze.obj", "mud", []),
                  ("fuze_mud_keep_uvs", MESHES / "fuze.obj", "mud", ["bake.keep_uvs=true"])]
    for name, src, preset, extra in cases:
        if isinstance(src, Path) and not src.exists():
            print(f"{name}: skipped ({src} is absent)")
            continue
        baked = bake_asset(src, preset, seed=1,
                           overrides=([] if a.quality == "none" else [f"quality={a.quality}"])
                           + [f"bake.resolution={res}"] + extra)
        t = flat_tilts(baked.result, a.away)
        print(f"{name}_tilt_median_deg: {np.median(t):.2f}")
        print(f"{name}_tilt_p95_deg: {np.percentile(t, 95):.2f}")
        print(f"{name}_tilt_p99_deg: {np.percentile(t, 99):.2f}")
        print(f"{name}_texels: {t.size}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
